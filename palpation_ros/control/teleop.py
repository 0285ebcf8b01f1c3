"""Bilateral teleoperation laws of seed 000 (Eq. 1-2): follower PD toward the leader, leader feedback.

All torques are N·m without gravity: the arm adds model-based gravity compensation, as Franka's
effort interface does. Joint vectors have 7 entries (rad, rad/s); every input is checked for shape
and NaN/Inf, because one bad sample would otherwise become a torque command.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from palpation_ros.config import check_length, check_positive, from_params, param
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
    kp_nm_per_rad: tuple = param((900.0, 900.0, 900.0, 900.0, 375.0, 225.0, 75.0),
                                 "Eq. 1 joint stiffness toward the leader (N·m/rad)")
    kd_nms_per_rad: tuple = param((36.7, 36.7, 36.7, 36.7, 12.2, 12.2, 6.1),
                                  "Eq. 1 joint damping toward the leader's velocity (N·m·s/rad)")
    leader_timeout_s: float = param(0.05, "leader state older than this -> hold the joints where they are (s)")
    rejoin_after_s: float = param(0.2, "a hold this long or longer ends in a smooth rejoin; a shorter one follows at "
                                       "once (s)")
    rejoin_s: float = param(1.0, "after a hold, the gap to the leader closes over at least this long (s)")
    rejoin_speed_rad_per_s: float = param(0.2, "... and with no joint faster than this (rad/s)")
    # The force guard, as in replay (control/path_tracking.py): above the ceiling the pad backs off
    # from the surface; above the limit the follower stops following, retreats straight up and holds
    # there until the leader's pad has been lifted ``reengage_height_m`` above where it was at the abort
    # (the operator's hand came away from the phantom).
    force_ceiling_n: float = param(8.0, "teleop: above this contact force the pad backs off straight up (N)")
    force_compliance_m_per_n: float = param(0.0003, "teleop: back-off per newton above the ceiling (m/N)")
    force_time_constant_s: float = param(0.02, "teleop: time constant of the back-off (s)")
    force_limit_n: float = param(15.0, "teleop: contact force above this aborts: retreat up and hold until the leader "
                                       "is lifted (N)")
    retreat_height_m: float = param(0.03, "teleop: how far an abort retreats up (m)")
    retreat_s: float = param(1.0, "teleop: duration of the abort's retreat (s)")
    reengage_height_m: float = param(0.01, "teleop: after an abort, the leader's pad must rise this far above where "
                                           "it was then (m)")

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
