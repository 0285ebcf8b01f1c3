"""The leader arm: a compliant Panda the operator moves, rendering the wall's feedback as Jᵀ F."""
from __future__ import annotations

import dataclasses

import numpy as np

from palpation_ros.config import from_params, param
from palpation_ros.control.teleop import gain_tuple, leader_feedback_torque
from palpation_ros.robots.arm_sim import ArmSim, ArmState
from palpation_ros.robots.panda_model import PandaModel


@dataclasses.dataclass(frozen=True)
class LeaderConfig:
    """The ``leader_arm`` section of a params file."""

    # Light damping: the arm should feel massless to the operator, yet not drift when let go.
    joint_damping_nms_per_rad: tuple = param((1.0, 1.0, 1.0, 1.0, 0.3, 0.3, 0.1),
                                             "joint damping felt by the operator (N·m·s/rad)")

    def __post_init__(self):
        object.__setattr__(self, "joint_damping_nms_per_rad",
                           gain_tuple("LeaderConfig", "joint_damping_nms_per_rad", self.joint_damping_nms_per_rad, 7))

    @classmethod
    def from_params(cls, params: dict) -> "LeaderConfig":
        return from_params(cls, params, "leader_arm parameters")


class LeaderArm:
    """Gravity-compensated and lightly damped; the operator's and the wall's wrenches act at the pad."""

    def __init__(self, model: PandaModel, config: LeaderConfig = LeaderConfig(), gui: bool = False):
        self.config = config
        self.sim = ArmSim(model, gui=gui)
        self.damping = np.array(config.joint_damping_nms_per_rad)

    def observe(self) -> ArmState:
        return self.sim.observe()

    def step(self, state: ArmState, operator_wrench: np.ndarray, feedback_wrench: np.ndarray) -> np.ndarray:
        """One tick: T = Jᵀ (F_operator + F_feedback) − D θ̇ (Eq. 2 for the feedback part)."""
        torque = leader_feedback_torque(state.jacobian, operator_wrench + feedback_wrench) - self.damping * state.dq
        return self.sim.step(state, torque)
