"""path_generator: rolls out the learned palpation path and publishes it for the follower's replay.

Loads ``model_file`` (written by ``palpation train``; ``model_name`` picks one of its models). On a
std_srvs/Trigger request on ``~/generate`` it takes the first window (50 samples at the model's
sample period) of the path to continue, from the contact span of ``bag`` when one is given, or else
from the follower's latest poses on /follower/ee_pose (the approach it is making), rolls out the
whole path of ``path_points`` samples (0: the mean length of the training demonstrations) and
publishes it on /path/generated (nav_msgs/Path, reliable keep-last, frame ``phantom``, poses stamped
one sample period apart from now, orientations left zero: "keep the pad's orientation"), as the
replay contract of nodes/follower_arm.py asks. The response says how many poses it published, or
why it could not.

The model learned its path on the demonstrations' phantom (the model file's); on another ``phantom``
the path is carried over surface-relatively (``palpation_ros/learning/surface.py``: the position
over the top surface normalised to its extent, the height over the local surface along its normal),
and so is the first window, from the bag's own phantom or from ``phantom``'s.
"""
from collections import deque

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from std_srvs.srv import Trigger

from palpation_ros.config import config_dir
from palpation_ros.learning.dataset import DatasetConfig, read_demonstration
from palpation_ros.learning.path import first_window_from_poses, load_model_file, model_phantom
from palpation_ros.learning.surface import carry_path
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.ros.diagnostics import CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.messages import path_msg, read_pose, stamp_seconds
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import LATCHED_QOS, STATE_READER_QOS
from palpation_ros.topics import OBSERVER_RATE_HZ, PHANTOM_FRAME

POSE_HISTORY = round(10 * OBSERVER_RATE_HZ)  # 10 s of /follower/ee_pose: more than a 50-sample window at 20 Hz


class PathGeneratorNode(PalpationNode):
    def __init__(self, **kwargs):
        super().__init__("path_generator", **kwargs)
        model_file = declare(self, "model_file", "models/path_tcn.pt",
                                      "model file from palpation train (relative: from the package root)")
        name = declare(self, "model_name", "", "which model of the file (empty: its first)")
        self.bag = declare(self, "bag", "", "take the first window from this bag (empty: from "
                                    "/follower/ee_pose)")
        self.phantom = Phantom.load(declare(self, "phantom", "silicone_block",
                                            "phantom name in config/phantoms/ (the one the path is for)"))
        self.pad_size_m = Pad(ConfigParameters(self, PadConfig).config).size_m
        self.declare_parameter("path_points", 0)
        path = model_file if model_file.startswith("/") else str(config_dir().parent / model_file)
        models, blob = load_model_file(path)
        self.model = models[name] if name else next(iter(models.values()))
        self.path_points = self.get_parameter("path_points").value or int(blob["path_points"])
        self.dataset = DatasetConfig.from_params(blob["dataset"])
        self.learned_on = Phantom.load(model_phantom(blob))  # the model's frame
        # A bag's first window is read once, now: reading a 3-minute bag takes tens of seconds on a
        # loaded machine, longer than a caller of ~/generate waits (the launcher: 30 s).
        self.bag_window = self.window_from_bag() if self.bag else None
        self.poses = deque(maxlen=POSE_HISTORY)
        self.follower = InputMonitor("follower_ee_pose", OBSERVER_RATE_HZ)
        self.create_subscription(PoseStamped, "/follower/ee_pose", self.receive_pose, STATE_READER_QOS)
        self.path_pub = CountingPublisher(self, PathMsg, "/path/generated", LATCHED_QOS)
        self.create_service(Trigger, "~/generate", self.generate)
        self.generated = 0
        self.diagnostics = Diagnostics(self, [self.follower])
        self.diagnostics.extra = lambda: [("model", self.model.name), ("paths_generated", str(self.generated))]
        self.get_logger().info(f"model '{self.model.name}' from {path}: paths of {self.path_points} poses, "
                               f"{self.model.period_s} s apart")

    def receive_pose(self, msg: PoseStamped) -> None:
        position, _ = read_pose(msg)
        stamp = stamp_seconds(msg.header)
        self.follower.received(stamp)
        self.poses.append((stamp, *position))

    def window_from_bag(self) -> np.ndarray:
        demo = read_demonstration(self.bag, self.dataset)  # in the phantom the bag names
        return carry_path(demo.xyz_m[:self.model.window], Phantom.load(demo.phantom), self.learned_on,
                          self.pad_size_m)

    def first_window(self) -> tuple[np.ndarray, str]:
        """The first window in the model's frame, and where it came from."""
        if self.bag:
            return self.bag_window, f"bag {self.bag}"
        poses = np.array(self.poses).reshape(-1, 4)
        window = first_window_from_poses(poses[:, 0], poses[:, 1:], self.phantom, self.model.window,
                                         self.model.period_s)
        return carry_path(window, self.phantom, self.learned_on, self.pad_size_m), "the follower's approach"

    def generate(self, request, response):
        try:
            window, source = self.first_window()
            path = carry_path(self.model.rollout(window, self.path_points), self.learned_on, self.phantom,
                              self.pad_size_m)
        except (ValueError, FileNotFoundError) as err:
            response.success, response.message = False, str(err)
            self.get_logger().warn(f"no path generated: {err}")
            return response
        self.path_pub.publish(path_msg(self.get_clock().now().nanoseconds * 1e-9, PHANTOM_FRAME, path, None, self.model.period_s))
        self.generated += 1
        response.success = True
        response.message = (f"published {len(path)} poses ({(len(path) - 1) * self.model.period_s:.1f} s) "
                            f"rolled out by '{self.model.name}' from {source}"
                            + (f", carried from {self.learned_on.name} onto {self.phantom.name}"
                               if self.learned_on.name != self.phantom.name else ""))
        self.get_logger().info(response.message)
        return response


def main(args=None):
    main_for(PathGeneratorNode, args)


if __name__ == "__main__":
    main()
