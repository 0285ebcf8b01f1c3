"""wall_model: the force-feedback wall of seed 000 (Eq. 3–4) on the phantom's cloud.

Waits for /phantom/points (latched), then answers every /leader/joint_states with a
/leader/feedback_wrench (world axes at the pad). The pad's pose comes from the leader's joints by
pinocchio's forward kinematics: the joint states are the control stream the leader publishes at
500 Hz, its /leader/ee_pose only an observer stream at 125 Hz (topics.py). Wall gains are settable
at run time.
"""
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState, PointCloud2

from palpation_ros.control.wall import VirtualWall, WallConfig
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.ros.diagnostics import WARN, CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.messages import read_joint_state, stamp_seconds, wrench_msg
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import COMMAND_QOS, LATCHED_QOS, STATE_READER_QOS
from palpation_ros.sensors.point_cloud import decode_cloud

WALL_RANGES = {"k1_n_per_m": (0.0, 1e5), "k2_n": (0.0, 1e6), "delta_z_m": (0.0, 0.05),
               "activation_distance_m": (0.001, 0.2), "neighbours": (1, 100000), "zref_refresh_m": (1e-5, 0.01),
               "max_orientation_error_rad": (0.0, 3.1416)}


class WallModelNode(PalpationNode):
    def __init__(self):
        super().__init__("wall_model")
        self.settings = ConfigParameters(self, WallConfig, WALL_RANGES, on_change=self.apply)
        self.leader_model = PandaModel(ConfigParameters(self, PandaConfig).config)
        self.wall = None
        self.cloud = None
        self.leader = InputMonitor("leader_joint_states", 500.0)
        self.active_ticks = self.ticks = 0
        self.create_subscription(PointCloud2, "/phantom/points", self.receive_cloud, LATCHED_QOS)
        # Answers each state as it arrives: no loop of its own.
        self.create_subscription(JointState, "/leader/joint_states", self.receive_state, STATE_READER_QOS)
        self.publisher = CountingPublisher(self, WrenchStamped, "/leader/feedback_wrench", COMMAND_QOS)
        self.diagnostics = Diagnostics(self, [self.leader])
        self.diagnostics.extra = lambda: [("cloud_points", str(0 if self.cloud is None else len(self.cloud[0]))),
                                          ("active_share", f"{self.active_ticks / max(self.ticks, 1):.3f}")]
        self.diagnostics.level_check = lambda: (WARN, "waiting for /phantom/points") if self.wall is None else (0, "ok")

    def apply(self, config: WallConfig) -> None:
        if self.cloud is not None:
            self.wall = VirtualWall(*self.cloud, config)

    def receive_cloud(self, msg: PointCloud2) -> None:
        try:
            self.cloud = decode_cloud(msg)
            self.wall = VirtualWall(*self.cloud, self.settings.config)
        except ValueError as err:
            self.get_logger().error(f"cannot use the phantom cloud: {err}")
            return
        self.get_logger().info(f"wall built on {len(self.cloud[0])} cloud points")

    def receive_state(self, msg: JointState) -> None:
        self.leader.received(stamp_seconds(msg.header))
        if self.wall is None:
            return
        try:
            q, _ = read_joint_state(msg)
            feedback = self.wall.wrench(*self.leader_model.tool_pose(q))
        except ValueError as err:
            self.get_logger().warn(f"ignored leader joint state: {err}", throttle_duration_sec=1.0)
            return
        self.ticks += 1
        self.active_ticks += feedback.active
        self.publisher.publish(wrench_msg(self.get_clock().now().to_msg(), feedback.wrench))


def main(args=None):
    main_for(WallModelNode, args)


if __name__ == "__main__":
    main()
