"""The follower arm: a Panda that mirrors the leader's joints (Eq. 1) and presses on the phantom.

Its world holds the phantom. Contact is the elastic model of ``phantoms/contact.py``: the pad's
contact wrench acts on the arm through the pad Jacobian, and it is what ``/follower/contact_wrench``
reports (the force the phantom exerts on the pad, world axes).
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from palpation_ros.control.teleop import FollowerGains, follower_pd_torque, hold_torque
from palpation_ros.phantoms.contact import ContactPatch, Pad, contact_patch, no_contact
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.arm_sim import ArmSim, ArmState
from palpation_ros.robots.panda_model import PandaModel

TABLE_COLOUR_RGBA = (0.55, 0.55, 0.58, 1.0)


class FollowerArm:
    def __init__(self, model: PandaModel, gains: FollowerGains, phantom: Phantom, pad: Pad, gui: bool = False):
        self.gains = gains
        self.phantom = phantom
        self.pad = pad
        self.sim = ArmSim(model, gui=gui)
        table = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.4, 0.5, 0.01], rgbaColor=TABLE_COLOUR_RGBA,
                                    physicsClientId=self.sim.client)
        p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=table, basePosition=[0.45, 0.0, -0.0101],
                          physicsClientId=self.sim.client)
        self.phantom_body = phantom.add_to_pybullet(self.sim.client)
        self.kp = np.array(gains.kp_nm_per_rad)
        self.kd = np.array(gains.kd_nms_per_rad)
        self.hold_damping = np.array(gains.hold_damping_nms_per_rad)
        self.contact: ContactPatch = no_contact(pad, np.eye(3))

    def observe(self) -> ArmState:
        return self.sim.observe()

    def step(self, state: ArmState, q_leader: np.ndarray, dq_leader: np.ndarray) -> ContactPatch:
        """One teleoperation tick: PD toward the leader's joints, with the phantom pushing back."""
        return self._step(state, follower_pd_torque(q_leader, dq_leader, state.q, state.dq, self.kp, self.kd))

    def hold(self, state: ArmState) -> ContactPatch:
        """One tick of the safe hold (stale leader): gravity compensation and damping only."""
        return self._step(state, hold_torque(state.dq, self.hold_damping))

    def _step(self, state: ArmState, command: np.ndarray) -> ContactPatch:
        self.contact = contact_patch(self.phantom, self.pad, state.position, state.rotation,
                                     state.twist[:3], state.twist[3:])
        self.sim.step(state, command, state.jacobian.T @ self.contact.wrench)
        return self.contact
