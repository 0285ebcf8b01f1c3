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


def _arm_state(model, q, dq=None):
    """The arm's state at joints ``q`` (at rest unless ``dq``), from pinocchio (the pad's pose and Jacobian)."""
    from palpation_ros.robots.arm_sim import ArmState

    position, rotation = model.tool_pose(q)
    return ArmState(np.asarray(q, dtype=float), np.zeros(7) if dq is None else dq, position, rotation,
                    model.tool_jacobian(q), np.zeros(6))


def test_teleop_force_guard_backs_off_aborts_retreats_and_reengages_when_the_leader_is_lifted():
    from palpation_ros.control.modes import TeleopMode, straight_up

    model = PandaModel()
    gains = FollowerGains()
    kp = np.array(gains.kp_nm_per_rad)
    mode = TeleopMode(gains, pad_height_m=PandaModel().pad_height_m)
    q0 = model.ready_q
    at_q0 = _arm_state(model, q0)
    jacobian = at_q0.jacobian

    def pad_shift_m(torque):
        """Where the commanded joint target moves the pad from q0 (m, rad): J Δq, Δq = τ / Kp at rest."""
        return jacobian @ (torque / kp)

    # Below the ceiling: Eq. 1 as it is.
    assert np.allclose(mode.step(at_q0, q0, np.zeros(7), 0.0, now_s=0.0, contact_force_n=5.0), 0.0)
    # 12 N, 4 N above the 8 N ceiling: the target backs off 4 × 0.3 mm straight up within a few time constants.
    for tick in range(1, 201):
        torque = mode.step(at_q0, q0, np.zeros(7), 0.0, now_s=tick * 1e-3, contact_force_n=12.0)
    assert mode.backoff_m == pytest.approx(1.2e-3, rel=1e-3) and not mode.aborted
    np.testing.assert_allclose(pad_shift_m(torque), [0, 0, 1.2e-3, 0, 0, 0], atol=1e-6)
    # Above the 15 N limit: aborted, with the reason; the target leaves the leader and rises 30 mm in 1 s.
    mode.step(at_q0, q0, np.zeros(7), 0.0, now_s=0.3, contact_force_n=16.0)
    assert mode.aborted and mode.aborts == 1 and "16.00 N above the 15 N limit" in mode.abort_reason
    # Half way at half time (minimum jerk), at the profile's peak speed of 1.875 × 30 mm/s: an arm moving
    # that fast gets no damping torque, so the torque is the position target's alone.
    on_profile = _arm_state(model, q0, 1.875 * 0.03 * straight_up(jacobian))
    midway = pad_shift_m(mode.step(on_profile, q0, np.zeros(7), 0.0, now_s=0.8, contact_force_n=0.0))
    np.testing.assert_allclose(midway, [0, 0, 0.015, 0, 0, 0], atol=1e-6)
    top = mode.step(at_q0, q0, np.zeros(7), 0.0, now_s=1.4, contact_force_n=0.0)
    np.testing.assert_allclose(pad_shift_m(top), [0, 0, 0.03, 0, 0, 0], atol=1e-6)
    # The hand still where it was at the abort (and 5 mm up): the follower stays up there.
    lifted_5_mm = q0 + 0.005 * straight_up(jacobian)
    for now_s, leader in ((2.0, q0), (2.1, lifted_5_mm)):
        np.testing.assert_allclose(mode.step(at_q0, leader, np.zeros(7), 0.0, now_s=now_s), top)
        assert mode.aborted
    # Lifted 12 mm, past the 10 mm to re-engage: it follows again, from the retreat's pose (no jump) ...
    lifted = q0 + 0.012 * straight_up(jacobian)
    np.testing.assert_allclose(mode.step(at_q0, lifted, np.zeros(7), 0.0, now_s=2.2), top, atol=1e-9)
    assert not mode.aborted and mode.rejoin is not None
    # ... and is on the leader once the rejoin's second is over.
    np.testing.assert_allclose(mode.step(at_q0, lifted, np.zeros(7), 0.0, now_s=3.3), kp * (lifted - q0), atol=1e-9)
    # A non-finite contact force aborts too, and a leader already high does not end the retreat early.
    mode.step(at_q0, lifted, np.zeros(7), 0.0, now_s=3.4, contact_force_n=float("nan"))
    assert mode.aborted and mode.aborts == 2 and "non-finite contact force" in mode.abort_reason
    mode.step(at_q0, q0 + 0.03 * straight_up(jacobian), np.zeros(7), 0.0, now_s=3.9)
    assert mode.aborted
    # Re-engaging counts from where the hand was at the abort (12 mm up), not from the follower's pad.
    mode.step(at_q0, lifted, np.zeros(7), 0.0, now_s=4.5)
    assert mode.aborted
    mode.step(at_q0, q0 + 0.025 * straight_up(jacobian), np.zeros(7), 0.0, now_s=4.6)
    assert not mode.aborted


def test_force_guard_parameters_are_checked():
    with pytest.raises(ValueError, match="force_limit_n .* must be above force_ceiling_n"):
        FollowerGains(force_ceiling_n=15.0, force_limit_n=15.0)
    with pytest.raises(ValueError, match="retreat_s must be finite and > 0"):
        FollowerGains(retreat_s=0.0)
    with pytest.raises(ValueError, match="reengage_height_m must be finite and > 0"):
        FollowerGains(reengage_height_m=float("nan"))
