"""The lockstep rig end to end: teleoperation tracking, the wall, contact while palpating, safety."""
from collections import deque

import numpy as np
import pytest

from palpation_ros.control.wall import WallConfig
from palpation_ros.sim.rig import TeleopRig
from palpation_ros.teleoperators.demonstrator import HandTarget


@pytest.fixture(scope="module")
def free_space():
    rig = TeleopRig(program="free_space", seed=3)
    # 10 s: the leader has travelled 10.8 of its 11.1 cm by then (20 s), tracked to 0.08 mm RMS either way.
    yield rig, rig.run(10.0).arrays()
    rig.close()


@pytest.fixture(scope="module")
def pressing():
    rig = TeleopRig(program="press", overrides={"demonstrator": {"press_force_n": [10.0, 10.0]}})
    yield rig, rig.run().arrays()
    rig.close()


@pytest.fixture(scope="module")
def palpating():
    rig = TeleopRig(program="palpation", seed=0)
    start = next(s.t0 for s in rig.demonstrator.segments if s.phase == "stroke")
    yield rig, rig.run(start + 6.0).arrays()
    rig.close()


def test_follower_tracks_the_leader_in_free_space(free_space):
    _, a = free_space
    error = np.linalg.norm(a["leader_position"] - a["follower_position"], axis=1)
    assert np.sqrt(np.mean(error ** 2)) < 0.002
    travelled = np.ptp(a["leader_position"], axis=0)
    assert travelled.max() > 0.05  # the demonstrator really moved the leader
    assert not a["wall_active"].any() and np.abs(a["feedback_wrench"]).max() == 0.0


def test_wall_stops_a_10_newton_push_within_delta_z_plus_3_mm(pressing):
    rig, a = pressing
    surface = rig.phantom.top_z_m
    pressing_down = np.isin(a["phase"], ["press", "hold"])
    assert a["operator_wrench"][a["phase"] == "hold", 2].mean() == pytest.approx(-10.0, abs=0.3)
    deepest = surface - a["leader_position"][pressing_down, 2].min()
    assert 0.0 < deepest < WallConfig().delta_z_m + 0.003
    assert a["feedback_wrench"][a["phase"] == "hold", 2].mean() == pytest.approx(10.0, abs=0.3)


def test_no_feedback_beyond_2_cm_from_the_cloud(pressing):
    rig, a = pressing
    points, _ = rig.phantom.surface_cloud()
    distance = np.min(np.linalg.norm(a["leader_position"][:, None, :] - points[None, ::7, :], axis=2), axis=1)
    far = distance > 0.021
    near = distance < 0.019
    assert far.any() and near.any()
    assert np.abs(a["feedback_wrench"][far]).max() == 0.0
    assert a["wall_active"][near].all()


def test_palpation_stroke_indents_millimetres_below_15_newtons(palpating):
    rig, a = palpating
    stroke = a["phase"] == "stroke"
    assert stroke.sum() > 5000
    indentation = a["indentation_m"][stroke]
    assert 0.001 < indentation.mean() < 0.008
    assert indentation.min() > 0.0  # the pad stays on the silicone all along the stroke
    force = np.linalg.norm(a["contact_wrench"][:, :3], axis=1)
    assert 1.0 < force[stroke].mean() and force.max() < 15.0
    assert np.ptp(a["follower_position"][stroke, 1]) > 0.04  # it slid along y (the stroke direction)
    # The skin saw it: tactile normal forces during the stroke, none 3 cm above the surface.
    taxels = a["tactile"][:, :, :, 0].sum(axis=(1, 2))
    in_stroke = np.isin(np.round(a["tactile_time_s"], 3), np.round(a["time_s"][stroke], 3))
    assert taxels[in_stroke].mean() > 1.0
    assert np.abs(taxels[:10]).max() < 0.1


def test_rig_is_deterministic_for_a_seed():
    runs = []
    for seed in (5, 5, 6):
        rig = TeleopRig(program="palpation", seed=seed)
        runs.append(rig.run(1.5).arrays())
        rig.close()
    for key in ("leader_position", "follower_q", "operator_wrench", "tactile"):
        np.testing.assert_array_equal(runs[0][key], runs[1][key])
    assert np.abs(runs[0]["operator_wrench"] - runs[2]["operator_wrench"]).max() > 0


def test_nan_wrench_is_refused_before_the_arm(palpating):
    rig, _ = palpating
    state = rig.leader.observe()
    with pytest.raises(ValueError, match="NaN/Inf"):
        rig.leader.step(state, np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]), np.zeros(6))
    with pytest.raises(ValueError, match="q_leader contains NaN/Inf"):
        rig.teleop.step(rig.follower.observe(), np.full(7, np.nan), np.zeros(7), 0.0)
    after = rig.leader.observe()
    np.testing.assert_array_equal(state.q, after.q)  # nothing was stepped
    assert np.isfinite(rig.leader.sim.last_motor_torque).all()


def test_bad_parameters_and_phantoms_are_named():
    with pytest.raises(ValueError, match="unknown phantom 'nope'"):
        TeleopRig(phantom="nope")
    with pytest.raises(ValueError, match="unknown program 'dance'"):
        TeleopRig(program="dance")
    with pytest.raises(ValueError, match="follower_arm parameters: .*kp_nm_per_rad needs 7 values"):
        TeleopRig(overrides={"follower_arm": {"kp_nm_per_rad": [1.0, 2.0]}})


def test_the_force_guard_aborts_a_press_retreats_and_follows_again_once_the_hand_lifts():
    # The demonstrator presses 6 N, over a guard lowered to a 3 N ceiling and a 5 N limit (15 N in
    # config/teleop.yaml), so its first stroke trips it in real contact.
    limit_n = 5.0
    rig = TeleopRig(program="palpation", seed=0, overrides={"demonstrator": {"press_force_n": [6.0, 6.0]},
                                                           "follower_arm": {"force_ceiling_n": 3.0,
                                                                            "force_limit_n": limit_n}})
    changes, rejoin_s = [], None  # (tick, aborted now, why); how long the rejoin takes
    for tick in range(20000):
        was = rig.teleop.aborted
        rig.step()
        if rig.teleop.aborted != was:
            changes.append((tick, rig.teleop.aborted, rig.teleop.abort_reason))
            rejoin_s = rejoin_s or (rig.teleop.rejoin[1] if rig.teleop.rejoin else None)
    rig.close()
    a = rig.recording.arrays()
    force = np.linalg.norm(a["contact_wrench"][:, :3], axis=1)
    assert changes and changes[0][1], f"no abort: max contact force {force.max():.2f} N"
    aborted = changes[0][0]
    assert f"above the {limit_n:g} N limit" in changes[0][2]
    # It pressed no harder than the limit, give or take one tick's rise, and retreated 30 mm in 1 s.
    assert force.max() < limit_n + 0.5, force.max()
    follower_z = a["follower_position"][:, 2]
    assert follower_z[aborted + 1200] - follower_z[aborted] > 0.025
    # It stayed up while the hand kept pressing, and followed again once the hand lifted from the stroke.
    assert len(changes) >= 2 and not changes[1][1], changes
    rejoined = changes[1][0]
    assert rejoined - aborted > 1000
    leader_z = a["leader_position"][:, 2]
    assert leader_z[rejoined] - leader_z[aborted] >= 0.01
    # The hand had stroked on (the gap is a stroke long), so the rejoin closes it at the joint speed
    # limit, in seconds, not at once; then the follower is on the leader again (out of contact: within 3 mm).
    gap_mm = 1e3 * np.linalg.norm(a["follower_position"] - a["leader_position"], axis=1)
    assert gap_mm[rejoined] > 50.0 and rejoin_s > 1.5
    assert np.abs(np.diff(a["follower_position"][rejoined:rejoined + 100], axis=0)).max() < 1e-4  # < 0.1 m/s
    after = slice(rejoined + int(1000 * rejoin_s) + 200, rejoined + int(1000 * rejoin_s) + 700)
    assert gap_mm[after].max() < 3.0, (rejoin_s, gap_mm[after].max(), force[after].max())


def leader_under_a_late_hand(late_ms: int, seconds: float = 2.2) -> np.ndarray:
    """The pad's height over the top (m), each ms: the rig's leader and wall, the hand's target going down
    at 40 mm/s to 5 mm under the surface and held there, its wrench applied ``late_ms`` after it was
    computed (a hand node answering over DDS)."""
    rig = TeleopRig()
    try:
        state, top = rig.leader.observe(), rig.phantom.top_z_m
        start = state.position.copy()
        late = deque([np.zeros(6)] * (late_ms + 1), maxlen=late_ms + 1)
        heights = []
        for tick in range(int(seconds * 1000)):
            target = HandTarget(np.array([start[0], start[1], max(top - 0.005, start[2] - 0.04 * tick * 1e-3)]),
                                state.rotation, 0.0, 0.0, "down")
            late.append(rig.demonstrator.wrench(target, state.position, state.rotation, state.twist))
            rig.leader.step(state, late[0], rig.wall.wrench(state.position, state.rotation).wrench)
            state = rig.leader.observe()
            heights.append(state.position[2] - top)
        return np.array(heights)
    finally:
        rig.close()


def test_the_wall_holds_a_hand_that_answers_20_ms_late():
    """A hand node answers each leader state over DDS: 20 ms late, it holds the pad where a prompt hand
    does. 40 ms late it goes through the wall (35 mm under the surface in this run, 89 mm in a slower
    descent: docs/operator.md), which is why the keyboard operator draws its screen in a thread of its own."""
    prompt, late = leader_under_a_late_hand(0), leader_under_a_late_hand(20)
    assert 0.0 < -prompt.min() < WallConfig().delta_z_m + 0.003
    assert abs(late.min() - prompt.min()) < 0.0005
    assert np.ptp(late[-700:]) < np.ptp(prompt[-700:]) + 0.0005  # settling as the prompt one does, not ringing
