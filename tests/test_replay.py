"""The follower's replay mode: timed paths, the force ceiling and the abort, in process and over DDS.

In process: ``TimedPath`` and ``PathReplay`` (control/path_tracking.py) driving the real follower
(PyBullet, pinocchio, the phantom's contact) at 1 kHz. Over DDS: ``follower_arm`` started with
``mode:=replay`` as its own process, a probe publishing nav_msgs/Path and reading the path status,
the pad pose and the contact wrench.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from palpation_ros.config import node_params, read_params_file
from palpation_ros.control.modes import ReplayMode
from palpation_ros.control.path_tracking import MIN_APPROACH_S, PathReplay, ReplayConfig, TimedPath
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.follower import FollowerArm
from palpation_ros.robots.panda_model import PandaConfig, PandaModel

from domains import domain_id

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "config" / "teleop.yaml"
DT_S = 0.001


def stroke_path(phantom: Phantom, depth_m: float, period_s: float = 0.05) -> np.ndarray:
    """Phantom-frame points: 1 cm above the surface at (0, -2 cm), down to ``depth_m`` below it,
    a 4 cm stroke along y at that depth, and up again."""
    top = float(phantom.height.max())
    above, pressed = top + 0.01, top - depth_m
    parts = [np.linspace([0.0, -0.02, above], [0.0, -0.02, pressed], 20),  # 1 s down
             np.linspace([0.0, -0.02, pressed], [0.0, 0.02, pressed], 80),  # 4 s stroke, 1 cm/s
             np.linspace([0.0, 0.02, pressed], [0.0, 0.02, above], 20)]
    return np.vstack(parts)


# -- the path and its execution, pure ----------------------------------------------------------------
def test_timed_path_interpolates_and_checks_its_input():
    rotations = np.stack([np.eye(3), pin.exp3(np.array([0.0, 0.0, 0.4]))])
    path = TimedPath(np.array([0.0, 2.0]), np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]), rotations)
    position, rotation = path.pose(0.5)
    np.testing.assert_allclose(position, [0.05, 0.0, 0.0])
    np.testing.assert_allclose(pin.log3(rotation), [0.0, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(path.pose(9.0)[0], [0.2, 0.0, 0.0])  # clamped at the end
    keep = pin.exp3(np.array([np.pi, 0.0, 0.0]))
    from_msg = TimedPath.from_poses([[0, 0, 0], [1, 0, 0], [2, 0, 0]], np.zeros((3, 4)), times_s=[5.0, 5.0, 5.0],
                                    period_s=0.1, keep_rotation=keep)
    np.testing.assert_allclose(from_msg.times_s, [0.0, 0.1, 0.2])  # stamps not increasing -> the period
    np.testing.assert_allclose(from_msg.rotations[2], keep)
    with pytest.raises(ValueError, match="pose 1 has a non-finite value in its positions"):
        TimedPath.from_poses([[0, 0, 0], [np.nan, 0, 0]], [[0, 0, 0, 1]] * 2)
    with pytest.raises(ValueError, match="pose 0 has no orientation"):
        TimedPath.from_poses([[0, 0, 0]], [[0, 0, 0, 0]])
    with pytest.raises(ValueError, match="no poses"):
        TimedPath.from_poses(np.zeros((0, 3)), np.zeros((0, 4)))
    with pytest.raises(ValueError, match="replay_force_ceiling_n"):
        ReplayConfig(replay_force_ceiling_n=20.0, replay_force_limit_n=15.0)
    with pytest.raises(ValueError, match="replay_retreat_s"):
        ReplayConfig(replay_retreat_s=float("nan"))


def test_replay_backs_off_above_the_ceiling_and_retreats_above_the_limit():
    config = ReplayConfig()
    path = TimedPath(np.array([0.0, 1.0]), np.zeros((2, 3)), np.stack([np.eye(3)] * 2))
    replay = PathReplay(path, config, np.array([0.0, 0.0, 0.01]), np.eye(3), now_s=0.0)
    assert replay.state == "approaching" and replay.start_s == pytest.approx(MIN_APPROACH_S)
    assert replay.target(0.25, 0.0, DT_S).position_m[2] == pytest.approx(0.005)  # half way, minimum jerk
    t = replay.start_s
    for _ in range(200):  # 0.2 s pressing 2 N above the ceiling
        target = replay.target(t, config.replay_force_ceiling_n + 2.0, DT_S)
        t += DT_S
    assert replay.state == "executing"
    assert target.position_m[2] == pytest.approx(2.0 * config.replay_force_compliance_m_per_n, rel=1e-3)
    replay.target(t, config.replay_force_limit_n + 1.0, DT_S)
    assert replay.state == "aborted" and "limit" in replay.reason
    lifted = replay.target(t + config.replay_retreat_s, 0.0, DT_S)
    assert lifted.position_m[2] == pytest.approx(target.position_m[2] + config.replay_retreat_height_m, abs=1e-4)
    assert replay.target(t + 5.0, float("nan"), DT_S).position_m[2] == pytest.approx(lifted.position_m[2])


# -- in process: the real follower on the silicone block -----------------------------------------------
@pytest.fixture(scope="module")
def follower():
    params = read_params_file(PARAMS)
    shared, own = node_params(params, "/**"), node_params(params, "follower_arm")
    arm = FollowerArm(PandaModel(PandaConfig.from_params(shared)), Phantom.load("silicone_block"),
                      Pad(PadConfig.from_params(shared)))
    yield arm, ReplayConfig.from_params(own)
    arm.sim.close()


def run_replay(arm: FollowerArm, config: ReplayConfig, path: TimedPath, extra_s: float = 1.0):
    arm.sim.reset(arm.sim.model.ready_q)
    state = arm.observe()
    mode = ReplayMode(config, arm.sim.model.ready_q)
    replay = mode.start(path, state.position, state.rotation, now_s=0.0)
    log = []
    for tick in range(int((replay.end_s + extra_s) / DT_S)):
        now = tick * DT_S
        state = arm.observe()
        contact = arm.apply(state, mode.step(state, float(np.linalg.norm(arm.contact.force_n)), now, DT_S))
        log.append((now, replay.state, state.position, mode.previous.position_m, np.linalg.norm(contact.force_n)))
    return replay, log


def test_follower_replays_a_pressing_stroke_in_process(follower):
    arm, config = follower
    phantom = arm.phantom
    points = stroke_path(phantom, depth_m=0.002)
    path = TimedPath.from_poses(points, np.zeros((len(points), 4)), period_s=0.05,
                                keep_rotation=phantom.rotation.T @ arm.sim.model.tool_pose(arm.sim.model.ready_q)[1])
    path = path.transformed(phantom.rotation, phantom.position_m)
    replay, log = run_replay(arm, config, path)
    assert replay.state == "done", replay.reason
    executing = [(p, target, f) for _, s, p, target, f in log if s == "executing"]
    errors = np.array([np.linalg.norm(p - target) for p, target, _ in executing])
    forces = np.array([f for *_, f in executing])
    stroke = forces[int(0.3 * len(forces)):int(0.7 * len(forces))]
    print(f"in-process replay: tracking RMS {1e3 * np.sqrt(np.mean(errors ** 2)):.2f} mm, "
          f"stroke force mean {stroke.mean():.2f} N, max {forces.max():.2f} N")
    assert np.sqrt(np.mean(errors ** 2)) < 0.002
    assert stroke.min() > 0.3, "the pad pressed on the silicone along the stroke"
    assert forces.max() < config.replay_force_ceiling_n + 1.0


def test_a_path_too_deep_presses_at_the_ceiling_or_aborts_never_beyond_the_limit(follower):
    arm, config = follower
    points = stroke_path(arm.phantom, depth_m=0.015)
    path = TimedPath.from_poses(points, np.zeros((len(points), 4)), period_s=0.05,
                                keep_rotation=arm.sim.model.tool_pose(arm.sim.model.ready_q)[1])
    path = path.transformed(arm.phantom.rotation, arm.phantom.position_m)
    replay, log = run_replay(arm, config, path, extra_s=config.replay_retreat_s + 0.5)
    forces = np.array([f for *_, f in log])
    print(f"15 mm deep path: {replay.state} {replay.reason}; max force {forces.max():.1f} N")
    # The limit is checked on the measured force, so one tick may exceed it before the retreat.
    assert forces.max() < config.replay_force_limit_n * 1.2
    if replay.state == "aborted":
        assert log[-1][4] < 0.5, "after the retreat the pad is off the silicone"


# -- over DDS: follower_arm mode:=replay as its own process ---------------------------------------------
def test_follower_arm_node_replays_a_path_over_dds(tmp_path):
    import rclpy
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from nav_msgs.msg import Path as PathMsg
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    from palpation_ros.ros.messages import path_msg
    from palpation_ros.ros.qos import LATCHED_QOS, STATE_READER_QOS

    domain = str(domain_id(__name__))
    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    log_path = tmp_path / "follower_arm.log"
    with open(log_path, "wb") as log:
        follower = subprocess.Popen([sys.executable, "-m", "palpation_ros.cli.main", "run", "follower_arm",
                                     "--ros-args", "--params-file", str(PARAMS), "-p", "follower_arm:mode:=replay",
                                     "-p", "wait_for_subscribers_s:=0.5"],
                                    env=env, stdout=log, stderr=subprocess.STDOUT)
    os.environ.update(ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node("_replay_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    statuses, poses, forces = [], [], []
    node.create_subscription(String, "/follower/path_status", lambda m: statuses.append(json.loads(m.data)),
                             LATCHED_QOS)
    node.create_subscription(PoseStamped, "/follower/ee_pose", lambda m: poses.append(
        np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])), STATE_READER_QOS)
    node.create_subscription(WrenchStamped, "/follower/contact_wrench",
                             lambda m: forces.append(m.wrench.force.z), STATE_READER_QOS)
    publisher = node.create_publisher(PathMsg, "/path/generated", LATCHED_QOS)
    phantom = Phantom.load("silicone_block")
    points = stroke_path(phantom, depth_m=0.002)

    def spin_until(condition, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not condition():
            assert follower.poll() is None, log_path.read_text()
            executor.spin_once(timeout_sec=0.02)
        return condition()

    try:
        assert spin_until(lambda: poses and statuses and publisher.get_subscription_count() > 0, 60), log_path.read_text()
        assert statuses and statuses[-1]["state"] == "idle"
        bad = path_msg(node.get_clock().now().nanoseconds * 1e-9, "phantom", points)
        bad.header.frame_id = "table"
        publisher.publish(bad)
        spin_until(lambda: False, 0.5)  # the topic keeps one path: let the follower take each in turn
        old_plan = node.get_clock().now().nanoseconds * 1e-9 - 60.0
        publisher.publish(path_msg(node.get_clock().now().nanoseconds * 1e-9, "phantom", points, start_s=old_plan))
        spin_until(lambda: False, 0.5)
        assert statuses[-1]["state"] == "idle", statuses[-1]
        publisher.publish(path_msg(node.get_clock().now().nanoseconds * 1e-9, "phantom", points))
        assert spin_until(lambda: statuses[-1]["state"] == "executing", 15), statuses
        executing = statuses[-1]
        assert executing["end_s"] - executing["start_s"] == pytest.approx(0.05 * (len(points) - 1), abs=0.01)
        forces.clear()
        assert spin_until(lambda: statuses[-1]["state"] in ("done", "aborted"), 30), statuses
        assert statuses[-1]["state"] == "done", statuses[-1]
        spin_until(lambda: False, 0.3)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        follower.send_signal(signal.SIGINT)
        follower.wait(timeout=20)
    text = log_path.read_text()
    assert "rejected the path on /path/generated: frame 'table'" in text
    assert re.search(r"rejected the path on /path/generated: it was stamped 6\d\.\d s ago", text), text
    final = phantom.to_world(points[-1])
    print(f"replay over DDS: final pad error {1e3 * np.linalg.norm(poses[-1] - final):.2f} mm, "
          f"max contact force {max(forces):.2f} N")
    assert np.linalg.norm(poses[-1] - final) < 0.002
    assert max(forces) > 0.3, "the pad pressed on the silicone"


def test_a_paths_status_keeps_its_execution_start_and_ignores_other_paths():
    from palpation_ros.control.path_tracking import path_status

    executing = path_status(json.dumps({"state": "executing", "path_stamp_s": 5.0, "start_s": 10.0}), 5.0,
                            {"state": "approaching"})
    done = path_status(json.dumps({"state": "done", "path_stamp_s": 5.0, "start_s": 10.3, "end_s": 20.0}), 5.0,
                       executing)
    assert executing["start_s"] == 10.0 and done == {"state": "done", "path_stamp_s": 5.0, "start_s": 10.0,
                                                     "end_s": 20.0}
    assert path_status(json.dumps({"state": "done", "path_stamp_s": 6.0}), 5.0, done) is None
    with pytest.raises(ValueError):
        path_status("{not json", 5.0, done)
