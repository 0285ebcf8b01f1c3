"""Bilateral teleoperation laws of seed 000 (Eq. 1-2): follower PD toward the leader, leader feedback.

All torques are N·m without gravity: the arm adds model-based gravity compensation, as Franka's
effort interface does. Joint vectors have 7 entries (rad, rad/s); every input is checked for shape
and NaN/Inf, because one bad sample would otherwise become a torque command.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from palpation_ros.config import check_length, check_positive, from_params
from palpation_ros.geometry import as_finite

N_JOINTS = 7


def gain_tuple(where: str, name: str, value, length: int) -> tuple:
    """``value`` as a tuple of ``length`` finite, non-negative floats, or a ValueError naming it."""
    try:
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: {name} must be a list of numbers ({err})") from err
    check_length(where, name, values, length)
    if not all(0.0 <= v < math.inf for v in values):
        raise ValueError(f"{where}: {name} must be finite and >= 0, got {list(values)}")
    return values


def _joints(name: str, value) -> np.ndarray:
    return as_finite(name, value, (N_JOINTS,))


def follower_pd_torque(q_leader, dq_leader, q_follower, dq_follower, kp, kd) -> np.ndarray:
    """Eq. 1: T_f = Kp(θ_l − θ_f) + Kd(θ̇_l − θ̇_f), N·m (Kp in N·m/rad, Kd in N·m·s/rad, diagonal)."""
    q_l, dq_l = _joints("q_leader", q_leader), _joints("dq_leader", dq_leader)
    q_f, dq_f = _joints("q_follower", q_follower), _joints("dq_follower", dq_follower)
    return _joints("kp", kp) * (q_l - q_f) + _joints("kd", kd) * (dq_l - dq_f)


def leader_feedback_torque(jacobian, wrench) -> np.ndarray:
    """Eq. 2: T_l = Jᵀ F, N·m.

    ``jacobian`` is the 6×7 world-aligned pad Jacobian (linear rows first), ``wrench`` is
    [Fx, Fy, Fz, Tx, Ty, Tz] in N and N·m about world axes at the pad origin.
    """
    return as_finite("jacobian", jacobian, (6, N_JOINTS)).T @ as_finite("wrench", wrench, (6,))


@dataclasses.dataclass(frozen=True)
class FollowerGains:
    """Follower PD gains, stale-leader hold and rejoin, and the force guard (the ``follower_arm`` section
    of a params file)."""

    # 1.5 × Franka's joint impedance example (config/teleop.yaml says why); the released script's
    # stiffnesses, a fifteenth of these, let contact push the pad centimetres off.
    kp_nm_per_rad: tuple = (900.0, 900.0, 900.0, 900.0, 375.0, 225.0, 75.0)
    kd_nms_per_rad: tuple = (36.7, 36.7, 36.7, 36.7, 12.2, 12.2, 6.1)
    leader_timeout_s: float = 0.05  # an older leader state -> hold the joints where they are
    rejoin_after_s: float = 0.2  # a hold this long or longer ends in a rejoin (shorter: follow at once)
    rejoin_s: float = 1.0  # after a hold, the gap to the leader closes over at least this long
    rejoin_speed_rad_per_s: float = 0.2  # ... and no faster than this per joint (peak)
    # The force guard, as in replay (control/path_tracking.py): above the ceiling the pad backs off
    # from the surface; above the limit the follower stops following, retreats straight up and holds
    # there until the leader's pad has been lifted ``reengage_height_m`` above where it was at the abort
    # (the operator's hand came away from the phantom).
    force_ceiling_n: float = 8.0
    force_compliance_m_per_n: float = 0.0003
    force_time_constant_s: float = 0.02
    force_limit_n: float = 15.0
    retreat_height_m: float = 0.03
    retreat_s: float = 1.0
    reengage_height_m: float = 0.01

    def __post_init__(self):
        for name in ("kp_nm_per_rad", "kd_nms_per_rad"):
            object.__setattr__(self, name, gain_tuple("FollowerGains", name, getattr(self, name), N_JOINTS))
        check_positive("FollowerGains", **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                                           if f.name not in ("kp_nm_per_rad", "kd_nms_per_rad")})
        if self.force_limit_n <= self.force_ceiling_n:
            raise ValueError(f"FollowerGains: force_limit_n ({self.force_limit_n} N) must be above "
                             f"force_ceiling_n ({self.force_ceiling_n} N)")

    @classmethod
    def from_params(cls, params: dict) -> "FollowerGains":
        return from_params(cls, params, "follower_arm parameters")
