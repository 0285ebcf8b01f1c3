"""follower_arm: the follower Panda over the phantom, mirroring the leader's joints (seed 000 Eq. 1).

At start it lifts its wrist camera over the phantom, renders one depth picture and publishes the
phantom's cloud (xyz + normals) latched on /phantom/points. Then, every tick: PD toward the latest
/leader/joint_states, the phantom's elastic contact pushing back; publishes /follower/joint_states,
/follower/ee_pose and /follower/contact_wrench (the force the phantom exerts on the pad, world).

Watchdog: when the leader stream is older than ``leader_timeout_s`` (default 50 ms), or carries
NaN/Inf, the arm holds where it is under gravity compensation and damping, says so, and resumes
when a valid stream returns.
"""
import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2, PointField

from palpation_ros.control.teleop import FollowerGains
from palpation_ros.nodes.common import (LATCHED_QOS, STATE_QOS, STATE_READER_QOS, WORLD_FRAME, ConfigParameters,
                                        CountingPublisher, Diagnostics, FixedRateLoop, InputMonitor, joint_state_msg,
                                        main_for, pose_msg, read_joint_state, stamp_seconds, string_parameter,
                                        wrench_msg)
from palpation_ros.nodes.leader_arm import ROBOT_DOCS
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.follower import FollowerArm
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.sensors.depth_camera import CameraConfig

GAIN_DOCS = {
    "kp_nm_per_rad": "Eq. 1 joint stiffness toward the leader (N·m/rad)",
    "kd_nms_per_rad": "Eq. 1 joint damping toward the leader's velocity (N·m·s/rad)",
    "leader_timeout_s": "leader state older than this -> safe hold (s)",
    "hold_damping_nms_per_rad": "joint damping while holding (N·m·s/rad)",
}
PAD_DOCS = {"rows": "taxel rows (along the pad's x)", "cols": "taxel columns (along the pad's y)",
            "taxel_pitch_m": "taxel spacing (m)", "samples_per_taxel": "contact samples per taxel pitch"}
CAMERA_DOCS = {"scan_height_m": "wrist camera height above the phantom for the one capture (m)",
               "mount_offset_m": "camera position from the pad origin, pad axes (m)",
               "voxel_m": "voxel size of the published cloud (m)"}


def cloud_msg(node: Node, points: np.ndarray, normals: np.ndarray) -> PointCloud2:
    """PointCloud2 with float32 x, y, z, normal_x, normal_y, normal_z in the world frame."""
    names = ("x", "y", "z", "normal_x", "normal_y", "normal_z")
    msg = PointCloud2(height=1, width=len(points), is_bigendian=False, is_dense=True, point_step=24,
                      row_step=24 * len(points),
                      fields=[PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                              for i, n in enumerate(names)])
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = WORLD_FRAME
    msg.data = np.hstack([points, normals]).astype(np.float32).tobytes()
    return msg


class FollowerArmNode(Node):
    def __init__(self):
        super().__init__("follower_arm")
        self.declare_parameter("rate_hz", 1000.0)
        self.declare_parameter("publish_every", 2)
        self.declare_parameter("gui", False)
        phantom = string_parameter(self, "phantom", "silicone_block", "phantom name in config/phantoms/")
        robot = ConfigParameters(self, PandaConfig, ROBOT_DOCS).config
        pad = ConfigParameters(self, PadConfig, PAD_DOCS, {"rows": (1, 16), "cols": (1, 16)}).config
        camera = ConfigParameters(self, CameraConfig, CAMERA_DOCS).config
        self.gains = ConfigParameters(self, FollowerGains, GAIN_DOCS, {"leader_timeout_s": (0.001, 1.0)},
                                      on_change=self.apply)
        self.arm = FollowerArm(PandaModel(robot), self.gains.config, Phantom.load(phantom), Pad(pad),
                               gui=self.get_parameter("gui").value)
        points, normals = self.arm.scan_phantom(camera)
        self.cloud_pub = CountingPublisher(self, PointCloud2, "/phantom/points", LATCHED_QOS)
        self.cloud_pub.publish(cloud_msg(self, points, normals))
        self.get_logger().info(f"published the wrist camera's cloud of '{phantom}': {len(points)} points")
        self.publish_every = self.get_parameter("publish_every").value
        self.leader = InputMonitor("leader_joint_states", self.get_parameter("rate_hz").value / self.publish_every)
        self.leader_q = self.leader_dq = None
        self.holding = True
        self.holds = 0
        self.rejected = 0
        leader = self.create_subscription(JointState, "/leader/joint_states", self.receive, STATE_READER_QOS)
        self.joint_pub = CountingPublisher(self, JointState, "/follower/joint_states", STATE_QOS)
        self.pose_pub = CountingPublisher(self, PoseStamped, "/follower/ee_pose", STATE_QOS)
        self.contact_pub = CountingPublisher(self, WrenchStamped, "/follower/contact_wrench", STATE_QOS)
        self.declare_parameter("wait_for_subscribers_s", 5.0)
        self.loop = FixedRateLoop(self, self.get_parameter("rate_hz").value, self.tick, poll=[leader],
                                  wait_for=[self.joint_pub, self.pose_pub, self.contact_pub],
                                  wait_timeout_s=self.get_parameter("wait_for_subscribers_s").value)
        self.diagnostics = Diagnostics(self, [self.leader])
        self.diagnostics.loop = self.loop
        self.diagnostics.extra = lambda: [("holding", str(self.holding)), ("holds", str(self.holds)),
                                          ("rejected_leader_states", str(self.rejected)),
                                          ("contact_force_n", f"{np.linalg.norm(self.arm.contact.force_n):.2f}")]
        self.diagnostics.level_check = lambda: (1, "holding: leader stream stale") if self.holding else (0, "ok")

    def apply(self, gains: FollowerGains) -> None:
        self.arm.kp, self.arm.kd = np.array(gains.kp_nm_per_rad), np.array(gains.kd_nms_per_rad)
        self.arm.hold_damping = np.array(gains.hold_damping_nms_per_rad)

    def receive(self, msg: JointState) -> None:
        try:
            self.leader_q, self.leader_dq = read_joint_state(msg)
        except ValueError as err:
            self.rejected += 1
            self.leader_q = None  # a bad sample never becomes a target: hold until a good one
            self.get_logger().warn(f"ignored leader joint state: {err}", throttle_duration_sec=1.0)
            return
        self.leader.received(stamp_seconds(msg.header))

    def tick(self) -> None:
        state = self.arm.observe()
        stale = self.leader_q is None or self.leader.age_s() > self.gains.config.leader_timeout_s
        if stale != self.holding:
            self.holding = stale
            self.holds += stale
            if stale:
                self.get_logger().warn("leader stream stale: holding position")
            else:
                self.get_logger().info("leader stream back: following")
        contact = self.arm.hold(state) if stale else self.arm.step(state, self.leader_q, self.leader_dq)
        if self.loop.ticks % self.publish_every == 0:
            self.joint_pub.publish(joint_state_msg(self, state.q, state.dq, self.arm.sim.last_motor_torque))
            self.pose_pub.publish(pose_msg(self, state.position, state.rotation))
            self.contact_pub.publish(wrench_msg(self, contact.wrench))

    def close(self) -> None:
        self.arm.sim.close()


def main(args=None):
    main_for(FollowerArmNode, args)


if __name__ == "__main__":
    main()
