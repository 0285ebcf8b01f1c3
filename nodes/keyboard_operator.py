"""keyboard_operator: a person at this terminal as the hand on the leader, and what the hand would feel.

It answers each /leader/joint_states with /leader/operator_wrench, as the scripted demonstrator does,
from the keys typed (``teleoperators/keyboard.py``: hold to move, tap for a step, space to press,
the workspace box, the press's 1 s dead-man release), and draws ``teleoperators/console_screen.py``
at ``screen_rate_hz`` (rich.live): the follower's pad over the phantom, the contact force, the
wall's feedback, the taxel map, the stiffness map, the tracking error, the recording and the follower's alerts, read
from /follower/ee_pose, /follower/contact_wrench, /leader/feedback_wrench, /tactile/image,
/follower/path_status, /diagnostics and the live stiffness map (/stiffness_map/probability and
/stiffness_map/inclusions: the map builds up under the pad). Those are taken only once per frame (the latest message of
each) by a second, never-spun node, so the screen costs no Python callback per 500 Hz message.

The screen is drawn in its own thread, so the hand answers each leader state at once. A frame takes
about 12 ms of rich's Python on a quiet machine, more on a busy one. Drawn in the executor's thread
it delayed the answers (the latency of the leader's states here had a p99 of 22-36 ms, quiet), and the
hand's wrench then acts on a leader that has moved on: in the lockstep rig a hand 40 ms late throws
the leader 89 mm through the wall (docs/operator.md), and in loaded graph runs the follower followed
it into the phantom until its force guard tripped.

``p`` calls /recorder/pause or /recorder/resume (std_srvs/Trigger). ``q`` (or Ctrl-C) sends SIGINT
to this terminal's foreground process group, as Ctrl-C does: under ``palpation launch teleop
--operator keyboard`` that is the launcher, which stops the whole graph and closes the bag.
Standard input and output must be a TTY; the terminal's settings are restored on every way out.
"""
import json
import os
import signal
import sys
import threading
import time
import traceback

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rich.console import Console
from rich.live import Live
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from palpation_ros.graph.diagnostics import status_values
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.ros.diagnostics import CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.loop import take_waiting
from palpation_ros.ros.messages import read_joint_state, read_pose, read_wrench, stamp_seconds, wrench_msg
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for, request_shutdown
from palpation_ros.ros.qos import COMMAND_QOS, LATCHED_QOS, STATE_READER_QOS
from palpation_ros.sensors.taxels import IMAGE_TOPIC, taxel_readings
from palpation_ros.teleoperators.console_screen import ScreenModel, render
from palpation_ros.teleoperators.demonstrator import HandImpedance, hand_wrench
from palpation_ros.teleoperators.keyboard import PAUSE, QUIT, KeyboardConfig, KeyboardHand, Workspace
from palpation_ros.teleoperators.terminal import NotATerminal, RawKeys, require_terminal

LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)  # the screen wants the newest only


class KeyboardOperatorNode(PalpationNode):
    start_errors = (NotATerminal,)  # started through a pipe or a redirect

    def __init__(self):
        require_terminal("keyboard_operator")  # before anything starts
        super().__init__("keyboard_operator")
        self.phantom = Phantom.load(declare(self, "phantom", "silicone_block", "phantom name in config/phantoms/"))
        rate_hz = declare(self, "screen_rate_hz", 15.0, "screen refreshes per second", 1.0, 60.0)
        self.config = ConfigParameters(self, KeyboardConfig).config
        self.hand_impedance = ConfigParameters(self, HandImpedance).config
        self.model = PandaModel(ConfigParameters(self, PandaConfig).config)
        start, rotation = self.model.tool_pose(self.model.ready_q)
        workspace = Workspace(self.phantom, self.config.workspace_margin_m, self.config.workspace_below_surface_m,
                              self.config.workspace_above_surface_m)
        self.hand = KeyboardHand(self.config, workspace, start, rotation)
        self.leader_position = None
        self.leader = InputMonitor("leader_joint_states", 500.0)
        self.publisher = CountingPublisher(self, WrenchStamped, "/leader/operator_wrench", COMMAND_QOS)
        self.create_subscription(JointState, "/leader/joint_states", self.receive, STATE_READER_QOS)
        self.recorder_clients = {name: self.create_client(Trigger, f"/recorder/{name}") for name in ("pause", "resume")}
        self.diagnostics = Diagnostics(self, [self.leader])
        self.diagnostics.extra = lambda: [("pressing", str(self.hand.pressing)), ("last", self.hand.message)]

        # The screen's inputs, on a node no executor serves: each frame takes what waits (keep-last 1).
        self.screen_node = rclpy.create_node("_keyboard_operator_screen", enable_rosout=False,
                                             start_parameter_services=False)
        watch = self.screen_node.create_subscription
        self.inputs = {"pose": watch(PoseStamped, "/follower/ee_pose", lambda _: None, LATEST),
                       "contact": watch(WrenchStamped, "/follower/contact_wrench", lambda _: None, LATEST),
                       "feedback": watch(WrenchStamped, "/leader/feedback_wrench", lambda _: None, LATEST),
                       "taxels": watch(Image, IMAGE_TOPIC, lambda _: None, LATEST),
                       "path": watch(String, "/follower/path_status", lambda _: None, LATCHED_QOS),
                       "diagnostics": watch(DiagnosticArray, "/diagnostics", lambda _: None, 50),
                       "map": watch(OccupancyGrid, "/stiffness_map/probability", lambda _: None, LATCHED_QOS),
                       "found": watch(MarkerArray, "/stiffness_map/inclusions", lambda _: None, LATCHED_QOS)}
        self.found_count = 0
        self.model_screen = ScreenModel(self.phantom, self.config.press_force_max_n)
        self.keys = RawKeys("keyboard_operator")
        self.live = Live(render(self.model_screen.state), console=Console(), auto_refresh=False)
        self.live.start()
        # The hand is read by the executor's thread (leader states, keys) and by the screen's.
        self.hand_lock = threading.Lock()
        self.create_timer(0.02, self.read_keys)
        # A waiting thread gets the GIL after this long (5 ms by default): the frame's pure-Python work
        # yields to an arriving leader state within 1 ms.
        sys.setswitchinterval(0.001)
        self.screen_stop = threading.Event()
        self.screen = threading.Thread(target=self.draw_every, args=(1.0 / rate_hz,), name="screen", daemon=True)
        self.screen.start()

    # -- the hand ---------------------------------------------------------------------------------
    def receive(self, msg: JointState) -> None:
        try:
            q, dq = read_joint_state(msg)
        except ValueError as err:
            self.get_logger().warn(f"ignored leader joint state: {err}", throttle_duration_sec=1.0)
            return
        self.leader.received(stamp_seconds(msg.header))
        position, rotation, _, twist = self.model.kinematics(q, dq)
        self.leader_position = position
        with self.hand_lock:
            self.hand.update(time.monotonic())
            target = self.hand.target()
        wrench = hand_wrench(self.hand_impedance, target, position, rotation, twist)
        self.publisher.publish(wrench_msg(self.get_clock().now().to_msg(), wrench))

    def read_keys(self) -> None:
        for key in self.keys.read():
            if self.leader_position is None and key != "q":
                self.hand.message = "the leader arm is not running yet: keys other than q are ignored"
                continue
            with self.hand_lock:
                action = self.hand.handle(key, time.monotonic())
            if action == QUIT:
                self.hand.message = "quitting: stopping the graph"
                # As Ctrl-C: SIGINT to this terminal's foreground group (the launcher and this node).
                os.killpg(os.getpgrp(), signal.SIGINT)
                request_shutdown()
            elif action == PAUSE:
                self.toggle_recording()

    def toggle_recording(self) -> None:
        if self.model_screen.graph.paused is None:
            self.hand.message = "not recording: no recorder in the graph (palpation launch ... --bag B)"
            return
        name = "resume" if self.model_screen.graph.paused else "pause"
        client = self.recorder_clients[name]
        if not client.service_is_ready():
            self.hand.message = f"the recorder's /recorder/{name} service is not there"
            return
        future = client.call_async(Trigger.Request())
        future.add_done_callback(lambda f: setattr(self.hand, "message", f"recorder: {f.result().message}"))

    # -- the screen (its own thread) ----------------------------------------------------------------
    def draw_every(self, period_s: float) -> None:
        """Draw a frame every ``period_s`` (s) until close; an error in a frame ends the node, as an
        error in a callback would."""
        try:
            while not self.screen_stop.wait(period_s):
                self.draw()
        except Exception:
            self.get_logger().error(f"the screen failed:\n{traceback.format_exc()}")
            self.exit_status = 1
            request_shutdown()

    def latest(self, name: str):
        last = None
        for message, _ in take_waiting(self.inputs[name]):
            last = message
        return last

    def draw(self) -> None:
        now = time.monotonic()
        model = self.model_screen
        pose, contact, feedback = self.latest("pose"), self.latest("contact"), self.latest("feedback")
        taxels, path = self.latest("taxels"), self.latest("path")
        if pose is not None:
            model.follower_pose(read_pose(pose)[0])
        if contact is not None:
            model.contact(read_wrench(contact)[:3])
        if feedback is not None:
            model.feedback(read_wrench(feedback)[:3])
        if taxels is not None:
            try:
                model.taxels(taxel_readings(taxels, taxels.height, taxels.width, IMAGE_TOPIC))
            except ValueError as err:
                self.get_logger().warn(f"ignored a taxel image: {err}", throttle_duration_sec=1.0)
        found = self.latest("found")
        if found is not None:
            self.found_count = sum(m.type == m.SPHERE for m in found.markers)
        stiffness = self.latest("map")
        if stiffness is not None:
            info = stiffness.info
            cells = np.asarray(stiffness.data, float).reshape(info.height, info.width)
            model.stiffness_map(np.where(cells >= 0, cells / 100.0, np.nan), (info.origin.position.x,
                                info.origin.position.y), info.resolution, self.found_count)
        if path is not None:  # latched: it comes once per change
            model.path_status = json.loads(path.data)
        for message, _ in take_waiting(self.inputs["diagnostics"]):
            for status in message.status:
                level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
                model.graph.status(status.name, level, status.message, status_values(status), now)
        model.leader_m = self.leader_position
        with self.hand_lock:
            self.hand.update(now)
            frame = model.frame(now, self.hand)
        self.live.update(render(frame), refresh=True)

    def close(self) -> None:
        self.screen_stop.set()
        self.screen.join(timeout=2.0)  # a frame blocked on a terminal that is gone must not hold the stop
        try:
            self.live.stop()
        finally:
            self.keys.close()
            self.screen_node.destroy_node()


def main(args=None):
    main_for(KeyboardOperatorNode, args)


if __name__ == "__main__":
    main()
