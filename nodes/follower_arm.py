"""follower_arm: the follower Panda over the phantom, in one of its modes (``mode``, settable at run time).

At start it lifts its wrist camera over the phantom, renders one depth picture and publishes the
phantom's cloud (xyz + normals) latched on /phantom/points, and the scene's URDF latched on
/robot_description (robots/description.py). Then, every tick, the phantom's elastic
contact pushing back, it publishes /follower/joint_states (every ``publish_every`` ticks, 500 Hz),
/follower/ee_pose and /follower/contact_wrench (the force the phantom exerts on the pad, world; observer
streams at ``observer_rate_hz``, 125 Hz, each wrench the strongest of its window), and moves by its mode
(``palpation_ros/control/modes.py``; this node wires their inputs and outputs to topics):

- ``teleop``: PD toward the latest /leader/joint_states (seed 000 Eq. 1). Watchdog: when the leader
  stream is older than ``leader_timeout_s`` (default 50 ms), or carries NaN/Inf, the arm holds its
  joints where they are, says so, and when a valid stream returns rejoins the leader smoothly
  (the gap closes over ``rejoin_s``: a lost link's return is no jump). Force guard: above
  ``force_ceiling_n`` the pad backs off; above ``force_limit_n`` it aborts (an ERROR in /diagnostics
  at once), retreats ``retreat_height_m`` up and holds until the leader's pad is lifted
  ``reengage_height_m``.
- ``replay``: executes the timed nav_msgs/Path last received on /path/generated (frame ``world`` or
  ``phantom``): approach, Cartesian tracking, a force ceiling on contact and an abort above the force
  limit (``palpation_ros/control/path_tracking.py``); without a path it holds its pose. It reports
  on /follower/path_status (latched std_msgs/String, JSON: state, path_stamp_s, start_s, end_s,
  reason). Pose timing: the path's header stamp is when pose 0 is to be reached (0 = after the
  approach), pose i at the pose stamps' offsets (or i × ``replay_path_period_s`` without them);
  an all-zero quaternion keeps the pad's orientation.
- ``track``: the pad follows a moving point (the beating heart's POI), PointStamped in mm on
  ``track_topic`` (default /heart/poi_predicted; /heart/poi = without prediction), each stamped with the
  time it is for, mapped into the world by ``palpation_ros/heart/track.py`` (the first target lands on
  the ready pad pose, 4 cm above the phantom, raised by ``track_offset_above_ready_m``; axes kept,
  mm → m). Each tick commands the target path at now + ``track_actuation_delay_s`` (the time the command
  takes effect), interpolated between the targets around it with its slope as velocity feedforward and
  held beyond the newest (without prediction: the newest sample, held); a real arm's actuation delay is
  emulated by a delay line of ``track_actuation_delay_s`` on the command, then the Cartesian PD
  (``control/cartesian.py``, track gains). It scores itself against the true POI (/heart/poi, stamps =
  sample times; the pad is compared at the same instant): ``tracking_rmse_mm`` in /diagnostics and a
  ``result:`` log line at shutdown.
"""
import collections
import json
import time

import numpy as np
# The wrist camera's scan (sensors/depth_camera.py) loads open3d while this node is built (1.2 s here):
# imported with the module instead, it loads before a launcher's start gate (palpation_ros/start_gate.py),
# while the graph's earlier processes start, not after the follower's turn has come.
import open3d  # noqa: F401
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import String

from palpation_ros.control.modes import ReplayMode, TeleopMode, TrackMode, requested_path
from palpation_ros.control.path_tracking import ReplayConfig
from palpation_ros.control.teleop import FollowerGains
from palpation_ros.examiner.config import ExaminerConfig
from palpation_ros.examiner.surface import SurveyedSurface
from palpation_ros.heart.config import TrackConfig
from palpation_ros.heart.track import Tracker, TrackingScore
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.description import robot_description
from palpation_ros.robots.follower import FollowerArm
from palpation_ros.robots.panda_model import FOLLOWER_JOINTS, PandaConfig, PandaModel
from palpation_ros.ros.diagnostics import ERROR, WARN, CountingPublisher, Diagnostics, InputMonitor, PeerClockOffset
from palpation_ros.ros.loop import FixedRateLoop
from palpation_ros.ros.messages import (cloud_msg, joint_state_msg, pose_msg, read_joint_state, read_path, read_point,
                                        stamp_seconds, wrench_msg)
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import LATCHED_QOS, SAMPLES_QOS, STATE_QOS, STATE_READER_QOS
from palpation_ros.sensors.depth_camera import CameraConfig
from palpation_ros.sensors.peak_hold import PeakHold
from palpation_ros.topics import OBSERVER_RATE_HZ, observer_every

MODES = ("teleop", "replay", "track")


class FollowerArmNode(PalpationNode):
    def __init__(self):
        super().__init__("follower_arm")
        rate_hz = declare(self, "rate_hz", 1000.0, "physics loop rate (Hz)")
        self.publish_every = declare(self, "publish_every", 2, "publish the state every this many ticks")
        self.contact_peak = PeakHold(observer_every(rate_hz / self.publish_every, declare(
            self, "observer_rate_hz", OBSERVER_RATE_HZ, "rate of /follower/ee_pose and /follower/contact_wrench "
            "(Hz; each contact wrench is the strongest since the last)")))
        phantom = declare(self, "phantom", "silicone_block", "phantom name in config/phantoms/")
        track_topic = declare(self, "track_topic", "/heart/poi_predicted",
                              "track mode: the PointStamped target (mm); /heart/poi = no prediction")
        robot = ConfigParameters(self, PandaConfig).config
        pad = ConfigParameters(self, PadConfig, {"rows": (1, 16), "cols": (1, 16)}).config
        camera = ConfigParameters(self, CameraConfig).config
        gains = ConfigParameters(self, FollowerGains, {"leader_timeout_s": (0.001, 1.0)},
                                 on_change=self.apply_gains).config
        replay = ConfigParameters(self, ReplayConfig, on_change=self.apply_replay).config
        self.track_config = ConfigParameters(self, TrackConfig).config
        self.declare_parameter("mode", "teleop", ParameterDescriptor(description=f"one of {', '.join(MODES)}"))
        self.mode = self.get_parameter("mode").value
        if self.mode not in MODES:
            raise ValueError(f"unknown mode '{self.mode}'; choose one of {', '.join(MODES)}")
        self.add_on_set_parameters_callback(self._validate_mode)
        self.add_post_set_parameters_callback(self._apply_mode)
        self.arm = FollowerArm(PandaModel(robot), Phantom.load(phantom), Pad(pad), gui=declare(self, "gui", False,
                                                                                              "open PyBullet's viewer"))
        model = self.arm.sim.model
        ready_position, ready_rotation = model.tool_pose(model.ready_q)
        # The leader's pad height, for the re-engage after an abort, on data of its own (the follower's
        # model data hold the follower's pose). The leader's arm is the same robot: one model.
        self.teleop = TeleopMode(gains, pad_height_m=model.with_own_data().pad_height_m)
        self.replay = ReplayMode(replay, model.ready_q)
        anchor = ready_position + np.array([0.0, 0.0, self.track_config.track_offset_above_ready_m])
        tracker = Tracker(self.track_config.track_actuation_delay_s, self.track_config.track_target_timeout_s, anchor)
        self.track = TrackMode(tracker, self.track_config.gains, ready_rotation, model.ready_q)
        # The scene's URDF, both arms, the pad and the phantom (the heart camera's origin at the track anchor).
        self.description_pub = CountingPublisher(self, String, "/robot_description", LATCHED_QOS)
        self.description_pub.publish(String(data=robot_description(robot, pad, self.arm.phantom, anchor)))

        points, normals = self.arm.scan_phantom(camera)
        self.cloud_pub = CountingPublisher(self, PointCloud2, "/phantom/points", LATCHED_QOS)
        self.cloud_pub.publish(cloud_msg(self.get_clock().now().to_msg(), points, normals))
        self.get_logger().info(f"published the wrist camera's cloud of '{phantom}': {len(points)} points")
        # The surface a replayed path follows and presses into. The examiner plans on the cloud, so it
        # gets the cloud, built as the examiner builds it from /phantom/points (float32 there).
        surface = declare(self, "replay_surface", "definition", "replay: the surface paths follow and press "
                          "into: the phantom's definition, or the wrist camera's cloud (examiner/surface.py)",
                          choices="definition, cloud")
        if surface not in ("definition", "cloud"):
            raise ValueError(f"unknown replay_surface '{surface}'; choose definition or cloud")
        self.path_surface = self.arm.phantom if surface == "definition" else SurveyedSurface.from_config(
            points.astype(np.float32).astype(float), self.arm.phantom.position_m, self.arm.phantom.rotation,
            ExaminerConfig.load(), name=self.arm.phantom.name)

        # teleop: the leader's joints
        self.leader = InputMonitor("leader_joint_states", rate_hz / self.publish_every)
        # At a site of its own the leader's stamps are on the console's clock (docs/sites.md, "Clocks").
        self.leader_clock = PeerClockOffset(self, declare(
            self, "clock_offset_from", "", "the site link's /diagnostics status giving the leader's clock offset "
            "('' = the leader shares this host's clock)"))
        self.leader_q = self.leader_dq = None
        self.rejected = 0
        polled = [self.create_subscription(JointState, "/leader/joint_states", self.receive, STATE_READER_QOS)]
        # replay: timed paths in, their execution state out
        self.create_subscription(Path, "/path/generated", self.receive_path, LATCHED_QOS)
        self.status_pub = CountingPublisher(self, String, "/follower/path_status", LATCHED_QOS)
        self.paths_received = self.paths_rejected = 0
        self.path_stamp_s = 0.0
        self.path_status = {"state": "idle"}
        self.publish_status()
        # track: the target, and the true POI it is scored against
        polled.append(self.create_subscription(PointStamped, track_topic, self.receive_track, SAMPLES_QOS))
        self.target_is_truth = track_topic == "/heart/poi"  # tracking without prediction
        if not self.target_is_truth:
            polled.append(self.create_subscription(PointStamped, "/heart/poi", self.receive_truth, SAMPLES_QOS))
        self.track_monitor = InputMonitor("track_target", 25.0)
        self.track_score = TrackingScore()
        self.track_leads_s = collections.deque(maxlen=250)  # stamp − arrival of the last targets (s)

        self.joint_pub = CountingPublisher(self, JointState, "/follower/joint_states", STATE_QOS)
        self.pose_pub = CountingPublisher(self, PoseStamped, "/follower/ee_pose", STATE_QOS)
        self.contact_pub = CountingPublisher(self, WrenchStamped, "/follower/contact_wrench", STATE_QOS)
        self.loop = FixedRateLoop(self, rate_hz, self.tick, poll=polled,
                                  wait_for=[self.joint_pub, self.pose_pub, self.contact_pub])
        self.diagnostics = Diagnostics(self, [self.leader] + ([self.track_monitor] if self.mode == "track" else []),
                                       self.loop)
        self.diagnostics.extra = lambda: [
            ("mode", self.mode), ("holding", str(self.teleop.holding)), ("holds", str(self.teleop.holds)),
            ("teleop_aborts", str(self.teleop.aborts)), ("force_backoff_mm", f"{1e3 * self.teleop.backoff_m:.2f}"),
            ("rejected_leader_states", str(self.rejected)), ("path_state", self.path_status["state"]),
            ("paths_received", str(self.paths_received)), ("paths_rejected", str(self.paths_rejected)),
            ("contact_force_n", f"{np.linalg.norm(self.arm.contact.force_n):.2f}"),
            ("contact_force_max_n", f"{self.contact_peak.largest_n:.4f}"), *self.track_report()]
        self.diagnostics.level_check = self.level
        self.steps = {"teleop": self.step_teleop, "replay": self.step_replay, "track": self.step_track}

    # -- parameters --------------------------------------------------------------------------------
    def level(self) -> tuple[int, str]:
        if self.mode == "teleop" and self.teleop.aborted:
            return ERROR, f"teleop aborted: {self.teleop.abort_reason}; lift the leader to re-engage"
        if self.mode == "teleop" and self.teleop.backoff_m > 1e-4:
            return WARN, f"backing off {1e3 * self.teleop.backoff_m:.1f} mm: contact force above the ceiling"
        if self.mode == "teleop" and self.teleop.holding:
            return WARN, "holding: leader stream stale"
        if self.mode == "replay" and self.path_status["state"] == "aborted":
            return WARN, f"path aborted: {self.path_status['reason']}"
        if self.mode == "track" and self.track.tracker.target.stale(time.time()):
            return WARN, "track: no current target, holding"
        return 0, "ok"

    def _validate_mode(self, parameters) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == "mode" and parameter.value not in MODES:
                return SetParametersResult(successful=False,
                                           reason=f"unknown mode '{parameter.value}'; choose one of {', '.join(MODES)}")
        return SetParametersResult(successful=True)

    def _apply_mode(self, parameters) -> None:
        for parameter in parameters:
            if parameter.name == "mode" and parameter.value != self.mode:
                self.get_logger().info(f"mode {self.mode} -> {parameter.value}")
                self.mode = parameter.value
                self.replay.stop()
                self.track.reset()
                self.track.tracker.delay.clear()

    def apply_gains(self, gains: FollowerGains) -> None:
        self.teleop.gains = gains

    def apply_replay(self, config: ReplayConfig) -> None:
        self.replay.config = config  # from the next path on

    # -- inputs ------------------------------------------------------------------------------------
    def receive(self, msg: JointState) -> None:
        try:
            self.leader_q, self.leader_dq = read_joint_state(msg)
        except ValueError as err:
            self.rejected += 1
            self.leader_q = None  # a bad sample never becomes a target: hold until a good one
            self.get_logger().warn(f"ignored leader joint state: {err}", throttle_duration_sec=1.0)
            return
        self.leader.received(stamp_seconds(msg.header), self.leader_clock.offset_s)

    def receive_path(self, msg: Path) -> None:
        """A new path replaces the current one (in replay mode; ignored, and said so, otherwise)."""
        self.paths_received += 1
        if self.mode != "replay":
            self.get_logger().warn(f"ignored a path on /path/generated: mode is '{self.mode}', not 'replay'")
            return
        state = self.arm.observe()
        positions, quaternions, stamps, start_stamp = read_path(msg)
        try:
            path = requested_path(msg.header.frame_id, positions, quaternions, stamps, start_stamp, self.ros_time_s(),
                                  self.replay.config, self.path_surface, state.rotation)
        except ValueError as err:
            self.paths_rejected += 1
            self.get_logger().error(f"rejected the path on /path/generated: {err}")
            return
        # The stamps are ROS time; the replay runs on the physics clock.
        now = self.sim_time_s()
        requested = now + (start_stamp - self.ros_time_s()) if start_stamp > 0 else None
        replay = self.replay.start(path, state.position, state.rotation, now, requested)
        self.path_stamp_s = start_stamp
        self.get_logger().info(f"executing a path of {len(path)} poses, {path.duration_s:.1f} s, "
                               f"after a {replay.approach_s:.1f} s approach")
        self.publish_status()

    def receive_track(self, msg: PointStamped) -> None:
        """A new target point (mm, heart frame); the first one fixes where the heart sits in the world."""
        try:
            point = np.array(read_point(msg))
        except ValueError as err:
            self.get_logger().warn(f"ignored a track target: {err}", throttle_duration_sec=1.0)
            return
        stamp, now = stamp_seconds(msg.header), time.time()
        self.track_monitor.received()  # its stamp is the time it is for, not when it was measured
        self.track_leads_s.append(stamp - now)
        tracker = self.track.tracker
        if tracker.mapping is None:
            self.get_logger().info(f"first target on {msg.header.frame_id or 'its frame'} {point.round(3).tolist()} mm "
                                   f"-> world {tracker.anchor_m.round(4).tolist()} m")
        tracker.add(stamp, point, now)
        if self.target_is_truth:
            self.receive_truth(msg)

    def receive_truth(self, msg: PointStamped) -> None:
        """The true POI at its sample time: the pad's error then is scored."""
        stamp = stamp_seconds(msg.header)
        if self.track_score.start_s == -np.inf:
            self.track_score.start_s = stamp + self.track_config.track_score_after_s
            self.track_score.end_s = self.track_score.start_s + self.track_config.track_score_for_s
        mapping = self.track.tracker.mapping
        if self.mode != "track" or mapping is None:
            return
        try:
            self.track_score.score(stamp, mapping.to_world(np.array(read_point(msg))))
        except ValueError:
            pass  # a NaN POI is not a score

    # -- outputs -----------------------------------------------------------------------------------
    def track_report(self) -> list[tuple[str, str]]:
        if self.mode != "track":
            return []
        lead = f"{1e3 * np.median(self.track_leads_s):.1f}" if self.track_leads_s else "nan"
        return [("track_targets", str(self.track_monitor.total)), ("track_target_lead_ms_median", lead),
                ("tracking_rmse_mm", f"{self.track_score.rmse_mm:.3f}"),
                ("tracking_max_mm", f"{self.track_score.max_mm:.3f}"), ("tracking_scored", str(self.track_score.count)),
                ("track_actuation_delay_ms", f"{1e3 * self.track.tracker.delay.delay_s:.1f}")]

    def publish_status(self) -> None:
        status = {"state": "idle"}
        replay = self.replay.replay
        if replay is not None:
            to_ros = self.ros_time_s() - self.sim_time_s()
            status = {"state": replay.state, "path_stamp_s": self.path_stamp_s, "start_s": replay.start_s + to_ros,
                      "end_s": replay.end_s + to_ros, "reason": replay.reason}
            if replay.state == "aborted":
                self.get_logger().error(f"path aborted: {replay.reason}; retreating")
        self.path_status = status
        self.status_pub.publish(String(data=json.dumps(status)))

    def sim_time_s(self) -> float:
        return self.loop.ticks / self.loop.rate_hz

    def ros_time_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- the loop ----------------------------------------------------------------------------------
    def step_teleop(self, state) -> np.ndarray:
        holding, aborted = self.teleop.holding, self.teleop.aborted
        force = float(np.linalg.norm(self.arm.contact.force_n))
        torque = self.teleop.step(state, self.leader_q, self.leader_dq, self.leader.age_s(), self.sim_time_s(), force)
        if self.teleop.aborted != aborted:
            if self.teleop.aborted:
                retreat_mm = 1e3 * self.teleop.gains.retreat_height_m
                self.get_logger().error(f"teleop aborted: {self.teleop.abort_reason}; retreating {retreat_mm:.0f} mm, "
                                        "lift the leader to re-engage")
            else:
                self.get_logger().info("the leader was lifted clear: following again")
            self.diagnostics.publish()  # the operator's screen shows it now, not at the next report
        elif self.teleop.holding != holding:
            if self.teleop.holding:
                self.get_logger().warn("leader stream stale: holding position")
            else:
                self.get_logger().info("leader stream back: following")
        return torque

    def step_replay(self, state) -> np.ndarray:
        before = self.replay.replay.state if self.replay.replay is not None else None
        force = float(np.linalg.norm(self.arm.contact.force_n))
        torque = self.replay.step(state, force, self.sim_time_s(), 1.0 / self.loop.rate_hz)
        if self.replay.replay is not None and self.replay.replay.state != before:
            self.publish_status()
        return torque

    def step_track(self, state) -> np.ndarray:
        torque = self.track.step(state, self.sim_time_s(), time.time(), 1.0 / self.loop.rate_hz)
        if self.track.following:
            self.track_score.record(time.time(), state.position)
        return torque

    def tick(self) -> None:
        state = self.arm.observe()
        contact = self.arm.apply(state, self.steps[self.mode](state))
        if self.loop.ticks % self.publish_every == 0:
            stamp = self.get_clock().now().to_msg()
            self.joint_pub.publish(joint_state_msg(stamp, state.q, state.dq, self.arm.sim.last_motor_torque,
                                                         FOLLOWER_JOINTS))
            # The observer streams (topics.py): the pose with every few states, the strongest contact of them.
            if self.contact_peak.offer(stamp, contact.wrench):
                self.pose_pub.publish(pose_msg(stamp, state.position, state.rotation))
                self.contact_pub.publish(wrench_msg(*self.contact_peak.take()))

    def close(self) -> None:
        if self.mode == "track":
            self.get_logger().info("result: " + ", ".join(f"{k}={v}" for k, v in self.track_report()))
        self.arm.sim.close()


def main(args=None):
    main_for(FollowerArmNode, args)


if __name__ == "__main__":
    main()
