"""examiner: palpates the phantom by a strategy, maps what the skin feels, and reports its inclusions.

The examination of ``palpation_ros/examiner/`` (the one ``palpation bench examine`` runs in the
lockstep rig) over the graph: the surface from the wrist camera's cloud on /phantom/points (the
phantom's definition gives only its frame, the registration /tf carries), the paths
(``Examination.palpate``: presses and slides, or the learned path) sent one by one on /path/generated
to the follower in replay mode (``replay_surface:=cloud``, its force regulation and 15 N abort), each
followed on /follower/path_status. What the skin felt during a path (/tactile/forces with the pad
pose on /follower/ee_pose, paired as a bag's are: ``examination/live.py``; the contact force on
/follower/contact_wrench) goes into the examiner's map when the path is done, and the next path is
chosen from it. When the strategy stops, the report (each inclusion's centre in the phantom frame,
diameter, depth and confidence; coverage, time, presses, largest force) is logged as a ``report:``
line, published latched on /examiner/report (std_msgs/String, JSON) and written to ``report_file``.
Parameters: the ``examiner`` section of config/examination.yaml.
"""
import collections
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import String

from palpation_ros.control.path_tracking import ReplayConfig
from palpation_ros.examination.config import ExaminationConfig, StiffnessMapConfig
from palpation_ros.examination.live import LiveRecord
from palpation_ros.examination.record import ReplayRun, TactileRecord
from palpation_ros.examiner.config import ExaminerConfig
from palpation_ros.examiner.examiner import STRATEGIES, Examination, roll_out_learned_path
from palpation_ros.examiner.surface import SurveyedSurface
from palpation_ros.geometry import matrix_from_quaternion
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.ros.diagnostics import ERROR, OK, CountingPublisher, Diagnostics, InputMonitor
from palpation_ros.ros.messages import path_msg, read_wrench, stamp_ns, stamp_seconds
from palpation_ros.ros.node import PalpationNode
from palpation_ros.ros.params import ConfigParameters, declare
from palpation_ros.ros.path_status import PathStatusWatch
from palpation_ros.ros.process import main_for
from palpation_ros.ros.qos import LATCHED_QOS, STATE_READER_QOS
from palpation_ros.sensors.point_cloud import decode_cloud
from palpation_ros.sensors.tactile import TactileConfig
from palpation_ros.sensors.taxels import FORCES_TOPIC, taxel_readings
from palpation_ros.topics import OBSERVER_RATE_HZ

STEP_PERIOD_S = 0.02
START_TIMEOUT_S = 30.0   # a path the follower has not started by then is reported and sent again
READINGS_TIMEOUT_S = 5.0  # after a path's end, how long its last readings may take to come


class ExaminerNode(PalpationNode):
    def __init__(self):
        super().__init__("examiner")
        self.config = ConfigParameters(self, ExaminerConfig).config
        self.phantom = Phantom.load(declare(self, "phantom", "silicone_block",
                                            "phantom name or YAML file: its frame only (the registration)"))
        self.strategy = declare(self, "strategy", "adaptive", "how to palpate", choices=", ".join(STRATEGIES))
        if self.strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy '{self.strategy}'; choose one of {', '.join(STRATEGIES)}")
        self.report_file = declare(self, "report_file", "", "write the report as JSON here (empty: no file)")
        sigma = declare(self, "receptive_field_sigma_m", TactileConfig.receptive_field_sigma_m,
                        "the skin's taxel receptive field width (m), as tactile_sensor's")
        force_target = declare(self, "replay_force_target_n", ReplayConfig.replay_force_target_n,
                               "the follower's surface-following force (N), as follower_arm's")
        self.pad = Pad(ConfigParameters(self, PadConfig).config)
        self.tactile = TactileConfig(receptive_field_sigma_m=sigma)
        self.replay = ReplayConfig(replay_follow_surface=True, replay_force_target_n=force_target)
        self.learned = None
        if self.strategy == "learned":   # a demonstration in the rig, once, before anything moves
            self.learned = roll_out_learned_path(self.config, tempfile.mkdtemp(prefix="examiner_"), self.pad.size_m)
        self.live = LiveRecord(self.pad.config.rows, self.pad.config.cols)
        self.forces = collections.deque(maxlen=round(120 * OBSERVER_RATE_HZ))   # (stamp s, |contact force| N)
        self.pad_now: tuple[np.ndarray, np.ndarray] | None = None
        self.pose_in = InputMonitor("follower_ee_pose", OBSERVER_RATE_HZ)
        self.taxels_in = InputMonitor("tactile_forces", 100.0)
        self.create_subscription(PointCloud2, "/phantom/points", self.receive_cloud, LATCHED_QOS)
        self.create_subscription(PoseStamped, "/follower/ee_pose", self.receive_pose, STATE_READER_QOS)
        self.create_subscription(Image, FORCES_TOPIC, self.receive_taxels, STATE_READER_QOS)
        self.create_subscription(WrenchStamped, "/follower/contact_wrench", self.receive_wrench, STATE_READER_QOS)
        self.path = PathStatusWatch(self)
        self.path_pub = CountingPublisher(self, PathMsg, "/path/generated", LATCHED_QOS)
        self.report_pub = CountingPublisher(self, String, "/examiner/report", LATCHED_QOS)
        self.surface: SurveyedSurface | None = None
        self.examination: Examination | None = None
        self.steps = None
        self.current = None   # (request, its TimedPath, stamp naming it, sent at monotonic s)
        self.held: list[TactileRecord] = []   # readings taken from the live pairing, not yet in a run
        self.report: dict | None = None
        self.failed = ""
        self.create_timer(STEP_PERIOD_S, self.step)
        self.diagnostics = Diagnostics(self, [self.pose_in, self.taxels_in])
        self.diagnostics.extra = self.diagnostic_values
        self.diagnostics.level_check = self.level

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- inputs ------------------------------------------------------------------------------------
    def receive_cloud(self, msg: PointCloud2) -> None:
        if self.surface is not None:
            return
        points, _ = decode_cloud(msg)
        self.surface = SurveyedSurface.from_config(points, self.phantom.position_m, self.phantom.rotation,
                                                   self.config, name=self.phantom.name)
        self.get_logger().info(f"surveyed the top from the wrist camera's {len(points)} points")

    def receive_pose(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        self.live.pose(stamp_ns(msg.header), (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        self.pad_now = np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w])
        self.pose_in.received(stamp_seconds(msg.header))

    def receive_taxels(self, msg: Image) -> None:
        try:
            readings = taxel_readings(msg, self.pad.config.rows, self.pad.config.cols, FORCES_TOPIC)
        except ValueError as err:
            self.get_logger().warn(f"ignored a taxel image: {err}", throttle_duration_sec=1.0)
            return
        self.live.reading(stamp_ns(msg.header), readings[..., :3])
        self.taxels_in.received(stamp_seconds(msg.header))

    def receive_wrench(self, msg: WrenchStamped) -> None:
        try:
            self.forces.append((stamp_seconds(msg.header), float(np.linalg.norm(read_wrench(msg)[:3]))))
        except ValueError:
            pass   # a NaN wrench: no force sample (the follower reports its own)

    # -- the examination ---------------------------------------------------------------------------
    def step(self) -> None:
        if self.report is not None or self.failed:
            return
        taken = self.live.take()
        if taken is not None and self.current is not None:   # before the first path: the pad at rest
            self.held.append(taken)
            self.examination.feel(taken)
        if self.steps is None:
            if self.surface is None or self.pad_now is None or self.path_pub.publisher.get_subscription_count() == 0:
                return   # no cloud, no pose or no follower listening yet
            self.examination = Examination(self.surface, self.pad, self.tactile, ExaminationConfig.load(),
                                           StiffnessMapConfig.load(), self.config, self.replay.replay_force_target_n,
                                           self.now_s, lambda: self.pad_now[0], streamed=True)
            self.steps = self.examination.palpate(self.strategy, self.learned)
            self.advance(None)
            return
        request, timed, stamp, sent = self.current
        state = self.path.status.get("state")
        if state not in ("executing", "done", "aborted"):
            if time.monotonic() - sent > START_TIMEOUT_S:
                self.get_logger().warn(f"the follower has not started the path in {START_TIMEOUT_S:.0f} s "
                                       f"(status {self.path.status or 'none'}): sending it again")
                self.send(request, timed)
            return
        if state == "executing":
            return
        settled_s = float(self.path.status["end_s"]) + self.config.settle_s
        waiting = self.live.origin_ns is None or not self.held or self.held_until_s() < settled_s
        if waiting and self.now_s() < settled_s + READINGS_TIMEOUT_S:
            return   # the skin's readings up to the settle are not all paired yet
        if waiting:
            self.get_logger().warn(f"the skin's readings stopped before the path's end ({READINGS_TIMEOUT_S:.0f} s "
                                   "ago): going on with what came")
        self.advance(self.run_of(timed, settled_s))

    def held_until_s(self) -> float:
        return self.live.origin_ns * 1e-9 + float(self.held[-1].time_s[-1])

    def run_of(self, timed, settled_s: float) -> ReplayRun:
        """What the path gave: the readings up to its settle, with the force and pressing at each."""
        record = _joined(self.held, self.pad.config.rows, self.pad.config.cols)
        stamps = (self.live.origin_ns or 0) * 1e-9 + record.time_s
        mine = stamps <= settled_s
        self.held = [_part(record, ~mine)] if (~mine).any() else []
        record, stamps = _part(record, mine), stamps[mine]
        forces = np.array(self.forces).reshape(-1, 2)
        at = np.clip(np.searchsorted(forces[:, 0], stamps, side="right") - 1, 0, None)
        force_n = forces[at, 1] if len(forces) else np.zeros(len(stamps))
        start = float(self.path.status["start_s"])
        pressing = np.array([start <= t <= float(self.path.status["end_s"]) and timed.pressing_at(t - start)
                             for t in stamps], dtype=bool)
        sent_s = self.current[2]
        window = forces[(forces[:, 0] >= sent_s) & (forces[:, 0] <= settled_s), 1] if len(forces) else np.zeros(0)
        status = self.path.status
        return ReplayRun("done" if status["state"] == "done" else "aborted", status.get("reason", ""),
                         float(window.max(initial=0.0)), record, force_n, pressing)

    def advance(self, run: ReplayRun | None) -> None:
        """Hand the last path's run to the examination; send the next path, or report."""
        try:
            request = next(self.steps) if run is None else self.steps.send(run)
        except StopIteration:
            self.finish()
            return
        rotation = _rotation(self.pad_now[1])
        self.send(request, request.timed(self.replay, self.surface, rotation))

    def send(self, request, timed) -> None:
        stamp = self.now_s()   # a unique stamp names the path in the follower's status; past = start at once
        quaternions = request.quaternions_xyzw   # all given (presses, slides) or all zero (the learned path)
        rotations = np.array([_rotation(q) for q in quaternions]) if np.any(quaternions) else None
        self.path_pub.publish(path_msg(stamp, request.frame_id, request.positions_m, rotations, start_s=stamp,
                                       times_s=request.times_s))
        self.current = (request, timed, stamp, time.monotonic())
        self.path.expect(stamp)

    def finish(self) -> None:
        try:
            report = self.examination.report(self.strategy)
        except ValueError as err:
            self.failed = str(err)
            self.get_logger().error(f"no report: {err}")
            return
        self.report = report.as_dict()
        text = json.dumps(self.report)
        self.report_pub.publish(String(data=text))
        if self.report_file:
            Path(self.report_file).write_text(text)
        self.get_logger().info("report: " + report.text().replace("\n", " |"))

    def diagnostic_values(self) -> list[tuple[str, str]]:
        exam = self.examination
        out = [("strategy", self.strategy), ("path_state", self.path.status.get("state", "none")),
               ("presses", str(exam.presses if exam else 0)), ("slides", str(exam.slides if exam else 0)),
               ("readings_mapped", str(exam.readings if exam else 0)), ("late_readings", str(self.live.late))]
        if self.report is not None:
            out += [("inclusions", str(len(self.report["inclusions"]))), ("time_s", f"{self.report['time_s']:.1f}"),
                    ("max_force_n", f"{self.report['max_force_n']:.2f}"), ("report_file", self.report_file)]
        return out

    def level(self) -> tuple[int, str]:
        if self.failed:
            return ERROR, f"no report: {self.failed}"
        if self.report is not None:
            return OK, f"reported {len(self.report['inclusions'])} inclusion(s)"
        return OK, "waiting for the cloud and the follower" if self.steps is None else "palpating"


def _rotation(quaternion_xyzw) -> np.ndarray:
    return matrix_from_quaternion(np.asarray(quaternion_xyzw, float))


def _joined(records: list[TactileRecord], rows: int, cols: int) -> TactileRecord:
    empty = TactileRecord(np.zeros(0), np.zeros((0, rows, cols, 3)), np.zeros((0, 3)), np.zeros((0, 3, 3)),
                          np.zeros((0, 3)))
    fields = ("time_s", "readings", "pad_position_m", "pad_rotation", "pad_velocity_m_s")
    return TactileRecord(*(np.concatenate([getattr(r, name) for r in [empty, *records]]) for name in fields))


def _part(record: TactileRecord, keep: np.ndarray) -> TactileRecord:
    return TactileRecord(record.time_s[keep], record.readings[keep], record.pad_position_m[keep],
                         record.pad_rotation[keep], record.pad_velocity_m_s[keep])


def main(args=None):
    main_for(ExaminerNode, args)


if __name__ == "__main__":
    main()
