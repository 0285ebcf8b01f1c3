"""The heart-motion graph (seed 001) with real nodes over real DDS, and the pieces it is built from.

- the online workflow in process: training runs in the background while ``update`` keeps returning at
  once; gaps while collecting are filled or restart the collection; the source schedule, the delay line,
  the target path and the tracking score;
- the track mode's law in lockstep on the PyBullet arm (phantom data, VAR): interpolating targets
  predicted H = 5 ahead beats holding H = 4 ones, and both beat no prediction;
- heart_motion_source + heart_motion_predictor as processes (TCN): the predictor trains while its input
  callbacks keep running (the longest input gap during training is measured), then publishes
  predictions; the end-to-end latency is measured from the message stamps;
- heart_motion_predictor (AR) fed by this test with gaps in the stream: filled, reset, reported;
- ``palpation launch heart`` with and without prediction: the follower tracks the POI, scored in the
  same window.

Each module run uses its own ROS_DOMAIN_ID (tests/domains.py).
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from palpation_ros.heart.config import PredictorConfig
from palpation_ros.heart.data import realistic
from palpation_ros.heart.online import OnlinePredictor, SampleAssembler
from palpation_ros.heart.source import SourceSchedule
from palpation_ros.heart.streaming import Sample
from palpation_ros.heart.track import DelayLine, PoiMapping, Tracker, TrackingScore, TrackTarget

from domains import domain_id

ROOT = Path(__file__).resolve().parents[1]
HEART_PARAMS = ROOT / "config" / "heart.yaml"
DOMAIN_ID = domain_id(__name__)
STARTED: list[subprocess.Popen] = []


# -- the library pieces ----------------------------------------------------------------------------------
def test_assembler_joins_parts_by_stamp_and_drops_incomplete_ones():
    assembler = SampleAssembler(2)
    assert assembler.add(100, 1, [1, 1, 1]) is None
    assert assembler.add(200, 0, [5, 5, 5]) is None  # an older stamp (100) is still missing parts
    assert assembler.add(200, 2, [7, 7, 7]) is None
    sample = assembler.add(200, 1, [6, 6, 6])
    assert sample.t_s == pytest.approx(200e-9)
    np.testing.assert_allclose(sample.aux_mm, [6, 6, 6, 7, 7, 7])
    assert assembler.incomplete == 1 and not assembler.parts
    for stamp in range(1000, 1000 + 2 * SampleAssembler.MAX_PENDING):  # the auxiliary points never come
        assert assembler.add(stamp, 0, [1, 1, 1]) is None
    assert len(assembler.parts) == SampleAssembler.MAX_PENDING
    assert assembler.incomplete == 1 + SampleAssembler.MAX_PENDING
    with pytest.raises(ValueError, match="part 3"):
        assembler.add(300, 3, [0, 0, 0])


def test_online_predictor_trains_in_the_background_and_fills_or_restarts_on_gaps():
    series = realistic(duration_s=120.0, seed=4)
    cfg = PredictorConfig(model="tcn", train_samples=200, tcn_max_epochs=8, max_horizon_steps=5)
    online = OnlinePredictor("tcn", cfg, series.dt_s)

    def feed(i):
        return online.update(Sample(series.t_s[i], series.poi_mm[i], series.aux_mm[i]))

    for k in range(50):
        feed(k)
    # a 2-sample gap is filled, a 10-sample gap restarts the collection
    feed(52)
    assert len(online.collected) == 53 and online.stats["collection_filled"] == 2
    feed(63)
    assert len(online.collected) == 1 and online.stats["collection_restarts"] == 1
    k = 64
    while online.state == "collecting":
        feed(k)
        k += 1
    assert online.state == "training"
    slowest = 0.0
    while online.state == "training" and k < series.n:  # samples keep coming while it trains
        start = time.perf_counter()
        assert feed(k) is None
        slowest = max(slowest, time.perf_counter() - start)
        k += 1
        time.sleep(0.01)
    online.close(timeout_s=30.0)  # in case it is still training: stop it, not the interpreter
    assert online.state == "ready", online.error
    # the settings were chosen from the collected samples: the window covers the beat and the TCN's field
    assert online.settings.components and online.settings.cfg.window_steps >= online.settings.cfg.tcn_receptive_field
    # Training takes seconds: an update() that waited for it would block that long. Tens of ms are
    # this 2-core machine descheduling the process now and then, which no thread layout avoids.
    assert slowest < 0.1, f"update() blocked {1e3 * slowest:.0f} ms while training"
    queued = online.stats["samples"]
    prediction = feed(k)
    # The first prediction uses H from the configured inference estimate (4); then H follows the
    # measured inference time (a loaded machine's slow first call can make it 5).
    assert prediction.valid and prediction.horizon_steps == 4
    assert online.horizon_steps == min(online.budget().horizon_steps(series.dt_s), cfg.max_horizon_steps)
    assert online.stream_stats["predictions"] >= cfg.train_samples  # warmed up on training + queued samples
    assert queued > cfg.train_samples + 64


def test_a_recorded_source_is_read_back_with_its_auxiliary_topics(tmp_path):
    from rclpy.serialization import serialize_message

    from palpation_ros.bags.writer import BagWriter
    from palpation_ros.heart.data import load
    from palpation_ros.ros.messages import point_msg

    series = realistic(duration_s=2.0, seed=1)
    topics = ["/heart/poi", "/heart/aux1", "/heart/aux2"]  # as heart_motion_source publishes (2 of its 3 APs)
    writer = BagWriter(tmp_path / "bag")
    for topic in topics:
        writer.add_topic(topic, "geometry_msgs/msg/PointStamped")
    for k in range(series.n):
        stamp = 1.8e9 + series.t_s[k]
        for topic, xyz in zip(topics, (series.poi_mm[k], series.aux_mm[k, :3], series.aux_mm[k, 3:6])):
            writer.write(topic, serialize_message(point_msg(stamp, xyz)), int(stamp * 1e9))
    writer.close()
    back = load(tmp_path / "bag", "/heart/poi", None)  # the source's default: the recorded /heart/aux<k>
    assert back.n == series.n and back.n_aux == 2
    np.testing.assert_allclose(back.aux_mm, series.aux_mm[:, :6], atol=1e-9)
    assert load(tmp_path / "bag", "/heart/poi", ()).n_aux == 0


def test_source_schedule_stamps_delays_and_loops():
    series = realistic(duration_s=0.2, seed=0)  # 5 samples
    schedule = SourceSchedule(series, 0.02)
    schedule.start(100.0)
    assert schedule.due(100.01) == []
    assert schedule.due(100.0601) == [(100.0, 0), (pytest.approx(100.04), 1)]
    assert [k for _, k in schedule.due(200.0)] == [2, 3, 4] and schedule.done
    looped = SourceSchedule(series, 0.0, loop=True)
    looped.start(0.0)
    stamps = [s for s, _ in looped.due(0.39)]
    assert len(stamps) == 10 and np.allclose(np.diff(stamps), 0.04)
    with pytest.raises(ValueError, match="sensing_delay_s"):
        SourceSchedule(series, -1.0)


def test_delay_line_target_and_score():
    line = DelayLine(0.1)
    for i in range(30):
        line.push(i * 0.01, i)
    assert line.pop(0.05) is None and line.pop(0.1) == 0 and line.pop(0.255) == 15
    mapping = PoiMapping(np.array([10.0, 0.0, 50.0]), np.array([0.5, 0.0, 0.1]))
    np.testing.assert_allclose(mapping.to_world([12.0, 1.0, 50.0]), [0.502, 0.001, 0.1])
    target = TrackTarget(timeout_s=0.1)
    assert target.at(0.0) is None
    target.update(1.00, [0.0, 0.0, 0.0], received_s=0.90)  # stamped with the time they are for
    target.update(1.04, [0.004, 0.0, 0.0], received_s=0.94)
    assert not target.update(1.04, [9.0, 9.0, 9.0], received_s=0.95)  # not newer: ignored
    position, velocity = target.at(1.01)  # between two points: interpolated, the slope as feedforward
    np.testing.assert_allclose(position, [0.001, 0.0, 0.0])
    np.testing.assert_allclose(velocity, [0.1, 0.0, 0.0])
    position, velocity = target.at(1.2)  # beyond the newest: held, no feedforward
    np.testing.assert_allclose(position, [0.004, 0.0, 0.0])
    np.testing.assert_allclose(velocity, 0.0)
    np.testing.assert_allclose(target.at(0.5)[0], 0.0)  # before the oldest: the oldest
    assert target.stale(1.2) and not target.stale(0.99)
    target.update(1.5, [0.010, 0.0, 0.0], received_s=1.3)  # after a gap: not interpolated across it
    np.testing.assert_allclose(target.at(1.3)[0], [0.004, 0.0, 0.0])
    score = TrackingScore(start_s=0.97, end_s=0.999)
    for i in range(11):
        score.record(0.9 + 0.01 * i, np.array([0.001 * i, 0.0, 0.0]))
    assert score.score(0.95, [0.0, 0.0, 0.0]) is None  # before the scored window
    assert score.score(0.995, [0.0, 0.0, 0.0]) == pytest.approx(9.5)
    assert score.score(0.999, [0.0, 0.0, 0.0]) is None  # after it
    assert score.score(1.5, [0.0, 0.0, 0.0]) is None  # not covered by the pad's history
    assert score.count == 1 and score.rmse_mm == pytest.approx(9.5)


def lockstep_tracking_rmse_mm(series, points_mm, lead_steps: int, sensing_s: float = 0.02) -> float:
    """The follower's track law (``Tracker``) on the arm, in lockstep: sample k arrives at t_k + sensing as
    a target stamped t_k + lead·Δt at ``points_mm[k]``; scored on the test part (after 600 samples)."""
    from palpation_ros.config import config_dir, node_params, read_params_file
    from palpation_ros.control.cartesian import cartesian_tracking_torque
    from palpation_ros.heart.config import load_configs
    from palpation_ros.robots.arm_sim import ArmSim
    from palpation_ros.robots.panda_model import PandaConfig, PandaModel

    _, track, _ = load_configs()
    model = PandaModel(PandaConfig.from_params(node_params(read_params_file(config_dir() / "teleop.yaml"), "/**")))
    arm = ArmSim(model)
    try:
        ready, rotation = model.tool_pose(model.ready_q)
        tracker = Tracker(track.track_actuation_delay_s, track.track_target_timeout_s, ready)
        dt, tick = series.dt_s, arm.timestep_s
        first, test = 560, 600
        score = TrackingScore(start_s=series.t_s[test])
        truth_mm = series.poi_mm
        k, scored = first, test
        tau = series.t_s[first] + sensing_s
        while scored < series.n:
            while k < series.n and series.t_s[k] + sensing_s <= tau + 1e-9:
                tracker.add(series.t_s[k] + lead_steps * dt, points_mm[k], tau)
                k += 1
            state = arm.observe()
            command = tracker.command(tau, tau)
            position, velocity = command if command is not None else (state.position, np.zeros(3))
            arm.step(state, cartesian_tracking_torque(state, position, velocity, rotation, np.zeros(3),
                                                      model.ready_q, track.gains))
            score.record(tau, arm.observe().position)
            while scored < series.n and series.t_s[scored] <= tau:
                score.score(series.t_s[scored], tracker.mapping.to_world(truth_mm[scored]))
                scored += 1
            tau += tick
        return score.rmse_mm
    finally:
        arm.close()


def test_track_law_in_lockstep_interpolated_prediction_beats_held_and_none():
    from palpation_ros.heart.compensate import prediction_paths
    from palpation_ros.heart.config import load_configs
    from palpation_ros.heart.data import read_csv

    cfg, _, _ = load_configs()
    series = read_csv(ROOT / "data" / "heart" / "phantom_heart.csv")
    paths, _ = prediction_paths(series, "var", cfg, 5, seed=0)
    valid = np.isfinite(paths[:, 4, 0])
    interpolated = lockstep_tracking_rmse_mm(series, np.where(valid[:, None], paths[:, 4], series.poi_mm), 5)
    held = lockstep_tracking_rmse_mm(series, np.where(valid[:, None], paths[:, 3], series.poi_mm), 4)
    none = lockstep_tracking_rmse_mm(series, series.poi_mm, 0)
    print(f"lockstep track law: H = 5 interpolated {interpolated:.3f} mm, H = 4 held {held:.3f} mm, "
          f"none {none:.3f} mm")
    assert interpolated < 0.6 * held
    assert interpolated < 0.25 * none and held < 0.5 * none


# -- nodes over DDS ---------------------------------------------------------------------------------------
def graph_env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


@pytest.fixture(autouse=True)
def _no_leftovers():
    yield
    while STARTED:
        proc = STARTED.pop()
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)


def start_node(module: str, *params: str) -> subprocess.Popen:
    args = [sys.executable, "-m", f"palpation_ros.nodes.{module}", "--ros-args", "--params-file", str(HEART_PARAMS)]
    for p in params:
        args += ["-p", f"{module}:{p}"]
    proc = subprocess.Popen(args, env=graph_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    STARTED.append(proc)
    return proc


def stop(proc: subprocess.Popen, timeout: float = 15.0) -> str:
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, f"exit code {proc.returncode}:\n{out[-3000:]}"
    return out


class Probe:
    """A node in this process: publishes POIs, collects predictions and the predictor's /diagnostics."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from rclpy.executors import SingleThreadedExecutor

        from palpation_ros.ros.qos import SAMPLES_QOS

        os.environ.update(ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("heart_test_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.predictions: list[tuple[float, float, np.ndarray]] = []  # (receive s, stamp s, mm)
        self.diagnostics: dict[str, str] = {}
        self.node.create_subscription(PointStamped, "/heart/poi_predicted", self._prediction, SAMPLES_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._diagnostics, 10)
        self.pois: list[tuple[float, np.ndarray]] = []  # (stamp s, mm)
        self.node.create_subscription(PointStamped, "/heart/poi", self._poi, SAMPLES_QOS)
        self.poi_pub = self.node.create_publisher(PointStamped, "/heart/poi", SAMPLES_QOS)

    def _prediction(self, msg) -> None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.predictions.append((time.time(), stamp, np.array([msg.point.x, msg.point.y, msg.point.z])))

    def _poi(self, msg) -> None:
        self.pois.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                          np.array([msg.point.x, msg.point.y, msg.point.z])))

    def _diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name == "heart_motion_predictor":
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def spin(self, seconds: float, until=None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
            if until is not None and until():
                return True
        return until is None

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe():
    p = Probe()
    yield p
    p.close()


def test_predictor_trains_in_the_background_then_predicts_with_measured_latency(probe):
    train = 150
    predictor = start_node("heart_motion_predictor", "model:=tcn", f"train_samples:={train}", "tcn_max_epochs:=40",
                           "tcn_patience:=40")
    # 60 s of data, more than the 40 s wait: collecting (6 s), training (2-16 s, the longer on a loaded
    # machine) and 60 predictions fit; the test stops the source once they came (16 s of data ran out
    # under load after 16 predictions).
    source = start_node("heart_motion_source", "data:=realistic:2", "generator_duration_s:=60.0",
                        "sensing_delay_s:=0.02")
    assert probe.spin(40.0, until=lambda: len(probe.predictions) >= 60), (
        f"no predictions; predictor diagnostics: {probe.diagnostics}")
    probe.spin(1.5)  # one more diagnostics round
    d = probe.diagnostics
    stop(source)
    log = stop(predictor)
    assert d["state"] == "ready" and d["model"] == "tcn", d
    # Training took a while and the input callbacks ran all along: every sample that arrived meanwhile
    # was taken (about 25 per second of training), none waited long.
    training_s = float(d["training_s"])
    while_training = int(d["samples_while_training"])
    assert training_s > 0.5, d
    assert while_training >= 0.5 * 25 * training_s, d
    gap_ms = float(d["input_gap_ms_max_training"])
    assert gap_ms < 400.0, f"input callbacks stalled {gap_ms} ms during training"
    # H from the latency budget with the measured inference time: 19 + inference + 3.3 + 136 ms, + 40 ms as the
    # follower interpolates between targets (config/heart.yaml interpolation_steps: 1) → 5
    assert d["horizon_steps"] == "5" and float(d["inference_ms_mean"]) > 0, d
    # End-to-end latency stamp → published: at least the sensing delay, and not much more.
    p50 = float(d["poi_to_prediction latency_p50_ms"])
    assert 20.0 <= p50 < 80.0, d
    assert int(d["gaps"]) == 0 and int(d["dropped_samples"]) == 0, d
    stamps = np.array([s for _, s, _ in probe.predictions])
    assert (np.diff(stamps) > 0).all() and np.median(np.diff(stamps)) == pytest.approx(0.04, abs=1e-3)
    # Each prediction is stamped with the time it is for, 5 samples after the sample it was made from: it
    # is closer to the POI then than that sample is (what holding the last sample would give). Paired by
    # stamp with the POIs this probe received (it may have missed the source's first few).
    h = 5
    poi = {round(s, 4): xyz for s, xyz in probe.pois}
    pairs = [(poi[round(s - h * 0.04, 4)], poi[round(s, 4)], p) for _, s, p in probe.predictions
             if round(s, 4) in poi and round(s - h * 0.04, 4) in poi]
    assert len(pairs) > 50
    error_ahead = np.sqrt(np.mean([np.sum((p - truth) ** 2) for _, truth, p in pairs]))
    error_hold = np.sqrt(np.mean([np.sum((last - truth) ** 2) for last, truth, _ in pairs]))
    assert error_ahead < 0.5 * error_hold, f"{h} ahead: {error_ahead:.3f} mm, hold last: {error_hold:.3f} mm"
    # the predictor's own live check says the same
    assert float(d["prediction_rmse_mm"]) < 0.5 * float(d["hold_last_rmse_mm"]), d
    assert "result: model=tcn" in log


def test_predictor_reports_gaps_in_the_stream(probe):
    predictor = start_node("heart_motion_predictor", "model:=ar", "train_samples:=60", "use_aux:=false")
    series = realistic(duration_s=9.0, seed=5)  # 225 samples: collecting (60), both gaps, then 65 to predict on
    from palpation_ros.ros.messages import point_msg

    # it runs, and its subscription (besides the probe's own) has matched this publisher
    assert probe.spin(20.0, until=lambda: probe.diagnostics.get("state") == "collecting"
                      and probe.poi_pub.get_subscription_count() >= 2)
    skip = set(range(100, 102)) | set(range(150, 160))  # a 2-sample gap (filled) and a 10-sample gap (reset)
    start = time.time()
    for k in range(series.n):
        if k not in skip:
            probe.poi_pub.publish(point_msg(start + series.t_s[k], series.poi_mm[k]))
        probe.spin(max(0.0, start + series.t_s[k] + 0.04 - time.time()))
    probe.spin(2.5)
    d = probe.diagnostics
    stop(predictor)
    assert d["state"] == "ready", d
    assert d["gaps"] == "2" and d["gap_filled_samples"] == "2" and d["gap_resets"] == "1", d
    # after the reset the AR warms up again (20 samples) and predicts on
    assert int(d["predictions"]) >= series.n - 60 - len(skip) - 2 * 20 - 10, d


# -- the launched graph ------------------------------------------------------------------------------------
RESULT = re.compile(r"tracking_rmse_mm=([\d.na]+), tracking_max_mm=[\d.]+, tracking_scored=(\d+)")


def launch_heart(tmp_path: Path, model: str) -> tuple[float, int, str]:
    logs = tmp_path / f"logs_{model}"
    cmd = [sys.executable, "-m", "palpation_ros.cli.main", "launch", "heart", "--data", "realistic:6", "--model", model,
           "--train-samples", "150", "--score-after", "10", "--duration", "17", "--domain-id", str(DOMAIN_ID),
           "--log-dir", str(logs)]
    out = subprocess.run(cmd, env=graph_env(), capture_output=True, text=True, timeout=150)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    match = RESULT.search(out.stdout)
    assert match, out.stdout[-3000:]
    return float(match.group(1)), int(match.group(2)), out.stdout


def test_launch_heart_follower_tracks_the_predicted_poi(tmp_path):
    predicted, scored, out = launch_heart(tmp_path, "var")
    assert "heart_motion_predictor" in out and "state=ready" in out, out[-3000:]
    none, scored_none, _ = launch_heart(tmp_path, "none")
    assert scored > 50 and scored_none > 50  # the same window, from 10 s after the first POI to the end
    print(f"follower tracking RMSE: {predicted:.3f} mm with VAR, {none:.3f} mm without prediction")
    assert predicted < 0.6 * none, (f"with prediction {predicted:.3f} mm, without {none:.3f} mm; the run with "
                                    f"prediction:\n{out[out.find('nodes:'):]}")
