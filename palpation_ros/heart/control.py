"""The follower's track-mode law: Cartesian PD on the tactile pad through its Jacobian (pure function).

τ = Jᵀ [K (x_d − x) + D (v_d − v);  K_r e_R − D_r ω] + Nᵀ [K_n (q_rest − q) − D_n q̇]

with e_R the rotation error (½ Σ r_i × r_d,i of the pad axes), N = I − J⁺J the null-space projector
(damped pseudo-inverse), and gravity left to ArmSim. The velocity feedforward v_d is the slope of the
target path, so a moving target is tracked without the lag a pure position spring would have.
"""
from __future__ import annotations

import numpy as np

from palpation_ros.heart.config import TrackConfig
from palpation_ros.robots.arm_sim import ArmState

PSEUDO_INVERSE_DAMPING = 1e-4


def rotation_error(rotation: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Small-angle rotation vector from ``rotation`` to ``target`` (world axes)."""
    return 0.5 * (np.cross(rotation[:, 0], target[:, 0]) + np.cross(rotation[:, 1], target[:, 1])
                  + np.cross(rotation[:, 2], target[:, 2]))


def cartesian_tracking_torque(state: ArmState, target_position_m: np.ndarray, target_velocity_m_per_s: np.ndarray,
                              target_rotation: np.ndarray, q_rest: np.ndarray, gains: TrackConfig) -> np.ndarray:
    """Joint torques (N·m, without gravity) that pull the pad to the target pose."""
    jac = state.jacobian
    force = gains.track_stiffness_n_per_m * (np.asarray(target_position_m) - state.position) \
        + gains.track_damping_ns_per_m * (np.asarray(target_velocity_m_per_s) - state.twist[:3])
    moment = gains.track_rotational_stiffness_nm_per_rad * rotation_error(state.rotation, target_rotation) \
        - gains.track_rotational_damping_nms_per_rad * state.twist[3:]
    tau = jac.T @ np.concatenate([force, moment])
    pinv = jac.T @ np.linalg.inv(jac @ jac.T + PSEUDO_INVERSE_DAMPING * np.eye(6))
    null = np.eye(jac.shape[1]) - pinv @ jac
    posture = gains.track_nullspace_stiffness_nm_per_rad * (q_rest - state.q) \
        - gains.track_nullspace_damping_nms_per_rad * state.dq
    return tau + null.T @ posture
