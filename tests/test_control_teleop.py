"""Eq. 1-2 teleoperation laws and the follower gains."""
import numpy as np
import pytest

from palpation_ros.config import node_params, read_params_file
from palpation_ros.control.teleop import (FollowerGains, follower_pd_torque, hold_torque,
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


def test_hold_torque_opposes_velocity():
    dq = np.array([0.1, -0.2, 0.0, 0.0, 0.5, 0.0, -1.0])
    damping = np.array([20.0, 20.0, 20.0, 20.0, 5.0, 5.0, 2.0])
    np.testing.assert_allclose(hold_torque(dq, damping), [-2.0, 4.0, 0, 0, -2.5, 0, 2.0])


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
    with pytest.raises(ValueError, match="dq contains NaN/Inf"):
        hold_torque(np.full(7, np.inf), np.ones(7))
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
    with pytest.raises(ValueError, match="hold_damping_nms_per_rad must be finite"):
        FollowerGains(hold_damping_nms_per_rad=(float("nan"),) * 7)
    with pytest.raises(ValueError, match="leader_timeout_s must be finite and > 0"):
        FollowerGains(leader_timeout_s=0.0)
    with pytest.raises(ValueError, match="follower_arm parameters: .*kp_nm_per_rad"):
        FollowerGains.from_params({"kp_nm_per_rad": [1.0, 2.0]})
