"""leader_arm: the leader Panda the operator moves, rendering the wall's feedback wrench as Jᵀ F.

Steps the arm at ``rate_hz`` (1 kHz); subscribes /leader/operator_wrench and
/leader/feedback_wrench (world axes at the pad); publishes /leader/joint_states every ``publish_every``
ticks (500 Hz), the control stream the follower, the wall and the hand follow, and /leader/ee_pose, an
observer stream, at ``observer_rate_hz`` (125 Hz). A wrench older than ``input_timeout_s`` counts
as zero: a hand that let go, a wall that went quiet.
"""
import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from sensor_msgs.msg import JointState

from palpation_ros.robots.leader import LeaderArm, LeaderConfig
from palpation_ros.robots.panda_model import LEADER_JOINTS, PandaConfig, PandaModel
from palpation_ros.ros.diagnostics import CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.loop import FixedRateLoop
from palpation_ros.ros.messages import joint_state_msg, pose_msg, read_wrench, stamp_seconds
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import COMMAND_QOS, STATE_QOS
from palpation_ros.topics import OBSERVER_RATE_HZ, observer_every


class LeaderArmNode(PalpationNode):
    def __init__(self):
        super().__init__("leader_arm")
        rate_hz = declare(self, "rate_hz", 1000.0, "physics loop rate (Hz)")
        self.timeout_s = declare(self, "input_timeout_s", 0.1, "an operator or feedback wrench older than this "
                                 "counts as zero (s)")
        gui = declare(self, "gui", False, "open PyBullet's viewer")
        robot = ConfigParameters(self, PandaConfig).config
        self.settings = ConfigParameters(self, LeaderConfig, on_change=self.apply)
        self.arm = LeaderArm(PandaModel(robot), self.settings.config, gui=gui)
        self.wrenches = {"operator": np.zeros(6), "feedback": np.zeros(6)}
        self.publish_every = declare(self, "publish_every", 2, "publish the state every this many ticks")
        state_hz = rate_hz / self.publish_every
        self.pose_every = observer_every(state_hz, declare(self, "observer_rate_hz", OBSERVER_RATE_HZ,
                                                           "rate of /leader/ee_pose (Hz)"))
        self.monitors = {"operator": InputMonitor("operator_wrench", state_hz),
                         "feedback": InputMonitor("feedback_wrench", state_hz)}
        inputs = [self.create_subscription(WrenchStamped, f"/leader/{k}_wrench", lambda m, k=k: self.receive(k, m),
                                           COMMAND_QOS) for k in ("operator", "feedback")]
        self.joint_pub = CountingPublisher(self, JointState, "/leader/joint_states", STATE_QOS)
        self.pose_pub = CountingPublisher(self, PoseStamped, "/leader/ee_pose", STATE_QOS)
        self.rejected = 0
        self.loop = FixedRateLoop(self, rate_hz, self.tick, poll=inputs,
                                  wait_for=[self.joint_pub, self.pose_pub])
        self.diagnostics = Diagnostics(self, list(self.monitors.values()), self.loop)
        self.diagnostics.extra = lambda: [("rejected_inputs", str(self.rejected))]

    def apply(self, config: LeaderConfig) -> None:
        self.arm.damping = np.array(config.joint_damping_nms_per_rad)

    def receive(self, which: str, msg: WrenchStamped) -> None:
        try:
            self.wrenches[which] = read_wrench(msg)
        except ValueError as err:
            self.rejected += 1
            self.get_logger().warn(f"ignored {which} wrench: {err}", throttle_duration_sec=1.0)
            return
        self.monitors[which].received(stamp_seconds(msg.header))

    def tick(self) -> None:
        operator, feedback = (self.wrenches[k] if self.monitors[k].age_s() < self.timeout_s else np.zeros(6)
                              for k in ("operator", "feedback"))
        state = self.arm.observe()
        torque = self.arm.step(state, operator, feedback)
        if self.loop.ticks % self.publish_every == 0:
            stamp = self.get_clock().now().to_msg()
            self.joint_pub.publish(joint_state_msg(stamp, state.q, state.dq, torque, LEADER_JOINTS))
            if self.loop.ticks % (self.publish_every * self.pose_every) == 0:
                self.pose_pub.publish(pose_msg(stamp, state.position, state.rotation))

    def close(self) -> None:
        self.arm.sim.close()


def main(args=None):
    main_for(LeaderArmNode, args)


if __name__ == "__main__":
    main()
