"""Cartesian tracking of the tactile pad: operational-space PD through the pad Jacobian (pure function).

τ = Jᵀ [K (x_d − x) + D (v_d − v);  K_r log(R_d Rᵀ) + D_r (ω_d − ω)] + N [K_n (q_rest − q) − D_n q̇]

with N = I − Jᵀ (J Jᵀ + λI)⁻¹ J the (symmetric, damped) null-space projector that keeps the elbow near
``q_rest`` without disturbing the pad, and gravity left to ``ArmSim``. The velocity feedforward
(v_d, ω_d) is the slope of the target path, so a moving target is tracked without the lag a pure
spring would have. Used by the heart-motion track mode and the exploration's palpation actions.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

PSEUDO_INVERSE_DAMPING = 1e-4


@dataclasses.dataclass(frozen=True)
class CartesianGains:
    stiffness_n_per_m: float
    damping_ns_per_m: float
    rotational_stiffness_nm_per_rad: float
    rotational_damping_nms_per_rad: float
    nullspace_stiffness_nm_per_rad: float
    nullspace_damping_nms_per_rad: float


def cartesian_tracking_torque(state, target_position_m: np.ndarray, target_velocity_m_per_s: np.ndarray,
                              target_rotation: np.ndarray, target_angular_velocity_rad_per_s: np.ndarray,
                              q_rest: np.ndarray, gains: CartesianGains) -> np.ndarray:
    """Joint torques (N·m, without gravity) that pull the pad to the target pose (world frame).

    ``state``: the arm's ``robots.arm_sim.ArmState`` (q, dq, pad position, rotation, twist, Jacobian)."""
    jac = state.jacobian
    force = (gains.stiffness_n_per_m * (np.asarray(target_position_m) - state.position)
             + gains.damping_ns_per_m * (np.asarray(target_velocity_m_per_s) - state.twist[:3]))
    moment = (gains.rotational_stiffness_nm_per_rad * pin.log3(target_rotation @ state.rotation.T)
              + gains.rotational_damping_nms_per_rad * (np.asarray(target_angular_velocity_rad_per_s)
                                                        - state.twist[3:]))
    null = np.eye(jac.shape[1]) - jac.T @ np.linalg.solve(jac @ jac.T + PSEUDO_INVERSE_DAMPING * np.eye(6), jac)
    posture = (gains.nullspace_stiffness_nm_per_rad * (q_rest - state.q)
               - gains.nullspace_damping_nms_per_rad * state.dq)
    return jac.T @ np.concatenate([force, moment]) + null @ posture
