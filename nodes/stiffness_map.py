"""stiffness_map: the live Bayesian stiffness map of the phantom's top, from what the skin feels.

Reads /tactile/forces (Image 32FC3, stamped with the follower state each reading was computed from)
and the pad pose on /follower/ee_pose, pairs them as a bag's are (``examination/live.py``) and feeds
the map ``palpation examine`` computes from a bag (``examination/stiffness_map.py``, on the
phantom's definition as examine's is): the same readings give the same map, whoever palpates
(teleoperation, the keyboard, a replay, the explorer, the examiner). It refits the map to the new
readings at most every ``update_period_s`` (0.5 s: the refits of a 100 s examination's readings took
3.8 s of CPU at that pace, 10.3 s at 5 a second), in a thread of its own, and publishes the latest
every ``1 / publish_rate_hz`` (5 Hz), frame ``phantom`` (docs/topics.md):

- /stiffness_map/probability: nav_msgs/OccupancyGrid, P(stiffer than ``inclusion_contrast`` × the
  background) per cell, 0-100, -1 off the top;
- /stiffness_map/mean and /stiffness_map/std: sensor_msgs/Image 32FC1 on the same cells, the
  posterior-mean stiffness ratio to the background and the standard deviation of its log (NaN off the top);
- /stiffness_map/inclusions: visualization_msgs/MarkerArray, a sphere per inclusion found at its
  estimated centre and depth, sized by its estimated diameter, its figures and confidence as text.

The map's settings are the ``stiffness_map`` section of config/examination.yaml, the gating the
``examine`` section's.
"""
import collections
import threading
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import Image
from visualization_msgs.msg import MarkerArray

from palpation_ros.examination.config import ExaminationConfig, StiffnessMapConfig
from palpation_ros.examination.live import LiveRecord
from palpation_ros.examination.stiffness_map import StiffnessMap
from palpation_ros.examiner.map import found_inclusions
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.ros.diagnostics import CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.messages import (float_image_msg, inclusion_markers_msg, occupancy_grid_msg, stamp_ns,
                                        stamp_seconds)
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import LATCHED_QOS, STATE_READER_QOS
from palpation_ros.sensors.tactile import TactileConfig
from palpation_ros.sensors.taxels import taxel_readings
from palpation_ros.topics import OBSERVER_RATE_HZ, PHANTOM_FRAME


class StiffnessMapNode(PalpationNode):
    def __init__(self, **kwargs):
        super().__init__("stiffness_map", **kwargs)
        self.phantom = Phantom.load(declare(self, "phantom", "silicone_block",
                                            "phantom name in config/phantoms/ or a phantom YAML file"))
        rate_hz = declare(self, "publish_rate_hz", 5.0, "how often the latest map is published (Hz)", 0.1, 50.0)
        self.update_period_s = declare(self, "update_period_s", 0.5, "the map is refitted to the new readings at "
                                       "most this often (s)", 0.05, 60.0)
        sigma = declare(self, "receptive_field_sigma_m", TactileConfig.receptive_field_sigma_m,
                        "the skin's taxel receptive field width (m), as tactile_sensor's")
        self.pad = Pad(ConfigParameters(self, PadConfig).config)
        config = ConfigParameters(self, StiffnessMapConfig).config
        self.examination = ExaminationConfig.load()
        self.map = StiffnessMap(self.phantom, self.pad, TactileConfig(receptive_field_sigma_m=sigma),
                                self.examination, config)
        self.top_m = float(np.nanmax(self.map.grid.thickness_m))
        self.live = LiveRecord(self.pad.config.rows, self.pad.config.cols)
        self.pose_in = InputMonitor("follower_ee_pose", OBSERVER_RATE_HZ)
        self.taxels_in = InputMonitor("tactile_forces", 100.0)
        self.create_subscription(PoseStamped, self.examination.pose_topic, self.receive_pose, STATE_READER_QOS)
        self.create_subscription(Image, self.examination.taxel_topic, self.receive_taxels, STATE_READER_QOS)
        self.grid_pub = CountingPublisher(self, OccupancyGrid, "/stiffness_map/probability", LATCHED_QOS)
        self.mean_pub = CountingPublisher(self, Image, "/stiffness_map/mean", LATCHED_QOS)
        self.std_pub = CountingPublisher(self, Image, "/stiffness_map/std", LATCHED_QOS)
        self.markers_pub = CountingPublisher(self, MarkerArray, "/stiffness_map/inclusions", LATCHED_QOS)
        self.rejected_taxels = 0
        self.update_ms: collections.deque = collections.deque(maxlen=100)
        self.inclusions = 0
        # The map is refitted in a thread of its own, at most every update_period_s, and the timer
        # publishes the latest at the set rate whatever a refit costs.
        self.lock = threading.Lock()
        self.latest: tuple | None = None
        self.stopping = threading.Event()
        self.period_s = 1.0 / rate_hz
        self.clock = self.get_clock()
        self.worker = threading.Thread(target=self.update_forever, name="stiffness_map_update", daemon=True)
        self.worker.start()
        self.create_timer(self.period_s, self.publish)
        self.diagnostics = Diagnostics(self, [self.pose_in, self.taxels_in])
        self.diagnostics.extra = self.report
        self.get_logger().info(f"mapping '{self.phantom.name}' ({self.map.grid.shape[0]} x {self.map.grid.shape[1]} "
                               f"cells) from {self.examination.taxel_topic} and {self.examination.pose_topic}, "
                               f"published at {rate_hz:g} Hz")

    def receive_pose(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        with self.lock:
            self.live.pose(stamp_ns(msg.header), (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        self.pose_in.received(stamp_seconds(msg.header))

    def receive_taxels(self, msg: Image) -> None:
        try:
            readings = taxel_readings(msg, self.pad.config.rows, self.pad.config.cols, self.examination.taxel_topic)
        except ValueError as err:
            self.rejected_taxels += 1
            self.get_logger().warn(f"ignored a taxel image: {err}", throttle_duration_sec=1.0)
            return
        with self.lock:
            self.live.reading(stamp_ns(msg.header), readings[..., :3])
        self.taxels_in.received(stamp_seconds(msg.header))

    def update_forever(self) -> None:
        while not self.stopping.is_set():
            started = time.perf_counter()
            try:
                self.refit()
            except Exception as err:   # the thread must not end unseen: say it, keep the last map
                self.get_logger().error(f"the map update failed: {err!r}", throttle_duration_sec=5.0)
            self.stopping.wait(max(0.0, self.update_period_s - (time.perf_counter() - started)))

    def refit(self) -> None:
        """The new readings into the map and, when they changed it, the messages of its snapshot."""
        started = time.perf_counter()
        with self.lock:
            record = self.live.take()
        if record is not None:
            self.map.add_record(record)
        if self.latest is not None and not self.map.dirty.any():
            return   # nothing new felt: the latest map stands
        snapshot = self.map.snapshot()
        stamp = self.clock.now().to_msg()
        found = [inc.as_dict() for inc in found_inclusions(snapshot.inclusions, self.phantom)]
        messages = (occupancy_grid_msg(stamp, PHANTOM_FRAME, snapshot.grid, snapshot.inclusion_probability,
                                       self.top_m),
                    float_image_msg(stamp, PHANTOM_FRAME, np.exp(snapshot.log_ratio_mean)),
                    float_image_msg(stamp, PHANTOM_FRAME, snapshot.log_ratio_std),
                    inclusion_markers_msg(stamp, PHANTOM_FRAME, found))
        with self.lock:
            self.latest, self.inclusions = messages, len(found)
        self.update_ms.append((time.perf_counter() - started) * 1e3)

    def publish(self) -> None:
        with self.lock:
            latest = self.latest
        if latest is None:
            return
        for publisher, msg in zip((self.grid_pub, self.mean_pub, self.std_pub, self.markers_pub), latest):
            publisher.publish(msg)

    def close(self) -> None:
        # Not joined: an update may take seconds on a loaded machine, longer than a stop may, and
        # what it would give is derived from the bag's readings. The thread ends with the process.
        self.stopping.set()

    def report(self) -> list[tuple[str, str]]:
        updates = np.array(list(self.update_ms) or [0.0])
        live = self.live
        return [("readings_mapped", str(self.map.readings)), ("inclusions", str(self.inclusions)),
                ("update_ms_p95", f"{np.percentile(updates, 95):.1f}"), ("late_readings", str(live.late)),
                ("stalled_readings", str(live.stalled)), ("rejected_messages", str(live.rejected + self.rejected_taxels))]


def main(args=None):
    main_for(StiffnessMapNode, args)


if __name__ == "__main__":
    main()
