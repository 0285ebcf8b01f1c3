"""demonstrator: the scripted hand on the leader, the seed-000 palpation expert of
``teleoperators/demonstrator.py`` (a person at a terminal: ``keyboard_operator``).

It reads /leader/joint_states (the pad pose and velocity follow from pinocchio) and answers each
with /leader/operator_wrench. The scripted clock starts at the first leader state once the follower
has been heard from (/follower/joint_states), as an operator starts once the follower is up: a
follower that starts late would otherwise begin far from a leader already on its way
(``wait_for_follower: false`` starts with the leader alone).
"""
import time

from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from sensor_msgs.msg import JointState

from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.ros.diagnostics import CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.messages import read_joint_state, stamp_seconds, wrench_msg
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import COMMAND_QOS, STATE_READER_QOS
from palpation_ros.teleoperators.demonstrator import Demonstrator, DemonstratorConfig, HandImpedance


class DemonstratorNode(PalpationNode):
    def __init__(self):
        super().__init__("demonstrator")
        phantom = Phantom.load(declare(self, "phantom", "silicone_block", "phantom name in config/phantoms/"))
        self.config = ConfigParameters(self, DemonstratorConfig).config
        self.model = PandaModel(ConfigParameters(self, PandaConfig).config)
        pad = Pad(ConfigParameters(self, PadConfig).config)
        start, _ = self.model.tool_pose(self.model.ready_q)
        hand = ConfigParameters(self, HandImpedance).config
        self.script = Demonstrator(self.config, phantom, start, pad.size_m, hand)
        self.started_s = None
        self.declare_parameter("wait_for_follower", True, ParameterDescriptor(
            description="start only once /follower/joint_states has been heard"))
        self.follower_seen = not self.get_parameter("wait_for_follower").value
        self.follower_sub = None if self.follower_seen else self.create_subscription(
            JointState, "/follower/joint_states", self.receive_follower, STATE_READER_QOS)
        self.leader = InputMonitor("leader_joint_states", 500.0)
        self.publisher = CountingPublisher(self, WrenchStamped, "/leader/operator_wrench", COMMAND_QOS)
        # Answers each leader state as it arrives: no loop of its own.
        self.create_subscription(JointState, "/leader/joint_states", self.receive, STATE_READER_QOS)
        self.diagnostics = Diagnostics(self, [self.leader])
        self.diagnostics.extra = lambda: [("phase", self.phase),
                                          ("elapsed_s", f"{self.elapsed_s():.1f}")]
        self.phase = "waiting"

    def elapsed_s(self) -> float:
        return 0.0 if self.started_s is None else time.monotonic() - self.started_s

    def receive(self, msg: JointState) -> None:
        try:
            q, dq = read_joint_state(msg)
        except ValueError as err:
            self.get_logger().warn(f"ignored leader joint state: {err}", throttle_duration_sec=1.0)
            return
        self.leader.received(stamp_seconds(msg.header))
        if self.started_s is None and self.follower_seen:
            self.started_s = time.monotonic()
            self.get_logger().info(f"leader seen: {self.script.config.program} demonstration starts")
        position, rotation, _, twist = self.model.kinematics(q, dq)
        target = self.script.target(self.elapsed_s())
        self.phase = target.phase if self.started_s is not None else "waiting"
        wrench = self.script.wrench(target, position, rotation, twist)
        self.publisher.publish(wrench_msg(self.get_clock().now().to_msg(), wrench))

    def receive_follower(self, msg: JointState) -> None:
        if not self.follower_seen:
            self.follower_seen = True
            self.get_logger().info("follower seen")
            # One message is all it needs: the follower's 500 Hz stream would cost it a core share.
            self.destroy_subscription(self.follower_sub)


def main(args=None):
    main_for(DemonstratorNode, args)


if __name__ == "__main__":
    main()
