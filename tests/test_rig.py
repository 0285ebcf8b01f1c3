"""The lockstep rig end to end: teleoperation tracking, the wall, contact while palpating, safety."""
import numpy as np
import pytest

from palpation_ros.control.wall import WallConfig
from palpation_ros.sim.rig import TeleopRig


@pytest.fixture(scope="module")
def free_space():
    rig = TeleopRig(program="free_space", seed=3)
    yield rig, rig.run(20.0).arrays()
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
