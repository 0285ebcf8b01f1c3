"""tactile_sensor: the 4 × 6 skin on the follower's pad, at 100 Hz.

Reads /follower/joint_states (pad pose and velocity from pinocchio), computes the pad's contact with
its own copy of the phantom (the same elastic model as the follower's) and publishes, stamped with
the follower state they were computed from, frame ``tactile_pad`` (``sensors/taxels.py``):
/tactile/image (sensor_msgs/Image 32FC1, rows × cols normal forces, N), /tactile/forces (Image 32FC3,
rows × cols × [normal, shear_x, shear_y], N, pad axes) and /tactile/wrench (their sum).
"""
import numpy as np
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import Image, JointState

from palpation_ros.phantoms.contact import Pad, PadConfig, contact_patch
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.panda_model import TOOL_FRAME, PandaConfig, PandaModel
from palpation_ros.ros.diagnostics import CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.loop import FixedRateLoop
from palpation_ros.ros.messages import read_joint_state, stamp_seconds, taxel_image_msg, wrench_msg
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import STATE_QOS, STATE_READER_QOS
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin
from palpation_ros.sensors.taxels import FORCES_TOPIC, IMAGE_TOPIC


class TactileSensorNode(PalpationNode):
    def __init__(self):
        super().__init__("tactile_sensor")
        self.declare_parameter("seed", 0)
        self.phantom = Phantom.load(declare(self, "phantom", "silicone_block", "phantom name in config/phantoms/"))
        self.model = PandaModel(ConfigParameters(self, PandaConfig).config)
        self.pad = Pad(ConfigParameters(self, PadConfig).config)
        config = ConfigParameters(self, TactileConfig, {"rate_hz": (1.0, 1000.0)}).config
        self.skin = TactileSkin(self.pad, config, seed=self.get_parameter("seed").value)
        self.follower = InputMonitor("follower_joint_states", 500.0)
        self.joints = self.joints_stamp = None
        follower = self.create_subscription(JointState, "/follower/joint_states", self.receive, STATE_READER_QOS)
        self.image_pub = CountingPublisher(self, Image, IMAGE_TOPIC, STATE_QOS)
        self.forces_pub = CountingPublisher(self, Image, FORCES_TOPIC, STATE_QOS)
        self.wrench_pub = CountingPublisher(self, WrenchStamped, "/tactile/wrench", STATE_QOS)
        self.loop = FixedRateLoop(self, config.rate_hz, self.tick, poll=[follower])
        self.diagnostics = Diagnostics(self, [self.follower], self.loop)

    def receive(self, msg: JointState) -> None:
        try:
            self.joints = read_joint_state(msg)
            self.joints_stamp = msg.header.stamp
        except ValueError as err:
            self.get_logger().warn(f"ignored follower joint state: {err}", throttle_duration_sec=1.0)
            return
        self.follower.received(stamp_seconds(msg.header))

    def tick(self) -> None:
        if self.joints is None:
            return
        position, rotation, _, twist = self.model.kinematics(*self.joints)
        readings = self.skin.read(contact_patch(self.phantom, self.pad, position, rotation, twist[:3], twist[3:]))
        # Stamped with the state the pad pose came from, so a reading lines up with /follower/ee_pose.
        self.image_pub.publish(taxel_image_msg(self.joints_stamp, readings[..., 0]))
        self.forces_pub.publish(taxel_image_msg(self.joints_stamp, readings))
        total = np.concatenate([TactileSkin.total_force(readings), np.zeros(3)])
        self.wrench_pub.publish(wrench_msg(self.joints_stamp, total, frame_id=TOOL_FRAME))


def main(args=None):
    main_for(TactileSensorNode, args)


if __name__ == "__main__":
    main()
