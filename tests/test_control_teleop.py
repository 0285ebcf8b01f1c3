"""Eq. 1-2 teleoperation laws and the follower gains."""
import numpy as np
import pytest

from palpation_ros.config import node_params, read_params_file
from palpation_ros.control.teleop import (FollowerGains, follower_pd_torque,
                                          leader_feedback_torque)
from palpation_ros.robots.panda_model import PandaModel

KP = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])  # Franka's joint impedance example
KD = np.array([30.0, 30.0, 30.0, 30.0, 10.0, 10.0, 5.0])


def test_pd_matches_hand_computed_value():
    q_l = np.array([0.1, 0.0, 0.0, -2.0, 0.0, 2.0, 0.8])
    q_f = np.array([0.0, 0.0, 0.0, -2.0, 0.0, 2.0, 0.7])
    dq_l = np.zeros(7)
    dq_f = np.array([0.0, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0])
    tau = follower_pd_torque(q_l, dq_l, q_f, dq_f, KP, KD)
    # joint 1: 600·0.1 = 60; joint 5: 10·(0 − 0.2) = −2; joint 7: 50·0.1 = 5.
    np.testing.assert_allclose(tau, [60.0, 0, 0, 0, -2.0, 0, 5.0], atol=1e-12)


def test_zero_error_gives_zero_torque():
    q = np.array([0.3, -0.2, 0.1, -2.0, 0.4, 2.1, 0.5])
    dq = np.array([0.1, 0.2, -0.1, 0.0, 0.3, -0.2, 0.1])
    np.testing.assert_array_equal(follower_pd_torque(q, dq, q, dq, KP, KD), np.zeros(7))


@pytest.mark.parametrize("bad", ["q_leader", "dq_leader", "q_follower", "dq_follower", "kp", "kd"])
def test_pd_rejects_nan_naming_the_argument(bad):
    args = dict(q_leader=np.zeros(7), dq_leader=np.zeros(7), q_follower=np.zeros(7),
                dq_follower=np.zeros(7), kp=KP, kd=KD)
    args[bad] = np.zeros(7)
    args[bad][3] = np.nan
    with pytest.raises(ValueError, match=f"^{bad} contains NaN/Inf"):
        follower_pd_torque(**args)


def test_wrong_shapes_and_inf_rejected():
    with pytest.raises(ValueError, match="q_leader must have shape"):
        follower_pd_torque(np.zeros(6), np.zeros(7), np.zeros(7), np.zeros(7), KP, KD)
    with pytest.raises(ValueError, match="jacobian must have shape"):
        leader_feedback_torque(np.zeros((7, 6)), np.zeros(6))
    with pytest.raises(ValueError, match="wrench contains NaN/Inf"):
        leader_feedback_torque(np.zeros((6, 7)), [0, 0, np.nan, 0, 0, 0])


def test_leader_feedback_is_jacobian_transpose_and_conserves_power():
    model = PandaModel()
    jac = model.tool_jacobian(model.ready_q)
    assert jac.shape == (6, 7) and np.abs(jac).max() > 0.1
    rng = np.random.default_rng(0)
    wrench = np.array([0.0, 0.0, 8.0, 0.3, -0.2, 0.05])
    tau = leader_feedback_torque(jac, wrench)
    np.testing.assert_allclose(tau, jac.T @ wrench)
    for _ in range(5):
        dq = rng.normal(size=7)
        # Virtual work: the power of the wrench on the pad twist equals the joint power.
        assert np.isclose(wrench @ (jac @ dq), tau @ dq, rtol=1e-12, atol=1e-12)
    # A pure upward push on the pad: the joint torques are the z row of J scaled by Fz.
    np.testing.assert_allclose(leader_feedback_torque(jac, [0, 0, 2.0, 0, 0, 0]), 2.0 * jac[2])


def test_follower_gains_defaults_match_params_file():
    gains = FollowerGains.from_params(node_params(read_params_file(), "follower_arm"))
    assert gains == FollowerGains()
    np.testing.assert_allclose(gains.kp_nm_per_rad, 1.5 * KP)  # config/teleop.yaml says why
    np.testing.assert_allclose(gains.kd_nms_per_rad, np.sqrt(1.5) * KD, atol=0.05)
    assert gains.leader_timeout_s == 0.05


def test_follower_gains_validation():
    with pytest.raises(ValueError, match="kp_nm_per_rad needs 7 values, got 6"):
        FollowerGains(kp_nm_per_rad=(1.0,) * 6)
    with pytest.raises(ValueError, match="kd_nms_per_rad must be finite and >= 0"):
        FollowerGains(kd_nms_per_rad=(1.0,) * 6 + (-1.0,))
    with pytest.raises(ValueError, match="kd_nms_per_rad must be finite"):
        FollowerGains(kd_nms_per_rad=(float("nan"),) * 7)
    with pytest.raises(ValueError, match="leader_timeout_s must be finite and > 0"):
        FollowerGains(leader_timeout_s=0.0)
    with pytest.raises(ValueError, match="follower_arm parameters: .*kp_nm_per_rad"):
        FollowerGains.from_params({"kp_nm_per_rad": [1.0, 2.0]})


def _state(q, dq=None):
    from palpation_ros.robots.arm_sim import ArmState

    return ArmState(np.asarray(q, dtype=float), np.zeros(7) if dq is None else np.asarray(dq, dtype=float),
                    np.zeros(3), np.eye(3), np.zeros((6, 7)), np.zeros(6))


def test_teleop_holds_where_the_stream_went_stale_and_rejoins_without_a_jump():
    from palpation_ros.control.modes import TeleopMode

    gains = FollowerGains()
    mode = TeleopMode(gains)
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    leader = q0 + 0.01
    mode.step(_state(q0), leader, np.zeros(7), 0.0, now_s=0.0)
    assert not mode.holding
    # Stale: the joints are held where they were (no torque there, a restoring one off it).
    assert np.allclose(mode.step(_state(q0), leader, np.zeros(7), 1.0, now_s=0.1), 0.0)
    assert mode.holding and mode.holds == 1
    pushed = mode.step(_state(q0 + 0.002), leader, np.zeros(7), 1.0, now_s=0.2)
    np.testing.assert_allclose(pushed, -0.002 * np.array(gains.kp_nm_per_rad))
    # Back after 0.9 s of holding, with the leader 0.1 rad away: at first the follower's target is the
    # hold's, so the push against the phantom goes on unchanged (no jump by the deflection) ...
    far = q0 + 0.1
    first = mode.step(_state(q0 + 0.002), far, np.zeros(7), 0.0, now_s=1.0)
    assert not mode.holding
    np.testing.assert_allclose(first, pushed, atol=1e-9)
    # ... the gap closes over max(rejoin_s, 1.875 × 0.1 / 0.2) = 1 s, on a minimum-jerk profile.
    halfway = mode.step(_state(q0), far, np.zeros(7), 0.0, now_s=1.5)
    np.testing.assert_allclose(halfway[:4], 0.05 * np.array(gains.kp_nm_per_rad[:4])
                               + 0.1 * 1.875 * np.array(gains.kd_nms_per_rad[:4]), rtol=1e-6)
    done = mode.step(_state(q0), far, np.zeros(7), 0.0, now_s=2.01)
    np.testing.assert_allclose(done, 0.1 * np.array(gains.kp_nm_per_rad))
    assert mode.rejoin is None
    # A hiccup shorter than rejoin_after_s (a stalled process, not a lost link): it follows at once.
    mode.step(_state(q0), far, np.zeros(7), 1.0, now_s=3.0)
    at_once = mode.step(_state(q0), far, np.zeros(7), 0.0, now_s=3.1)
    np.testing.assert_allclose(at_once, 0.1 * np.array(gains.kp_nm_per_rad))
    assert mode.rejoin is None
