"""The follower arm: a Panda whose pad presses on the phantom.

Its world holds the phantom; its modes (``control/modes.py``) give the torque. Contact is the
elastic model of ``phantoms/contact.py``: the pad's contact wrench acts on the arm through the pad
Jacobian, and it is what ``/follower/contact_wrench`` reports (the force the phantom exerts on the
pad, world axes).
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from palpation_ros.phantoms.contact import ContactPatch, Pad, contact_patch, no_contact
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.arm_sim import ArmSim, ArmState
from palpation_ros.robots.panda_model import PandaModel
from palpation_ros.sensors.depth_camera import CameraConfig, capture_cloud

TABLE_COLOUR_RGBA = (0.55, 0.55, 0.58, 1.0)


class FollowerArm:
    """The arm in its world with the phantom; ``apply`` steps it under a mode's torque
    (``control/modes.py``) with the phantom pushing back."""

    def __init__(self, model: PandaModel, phantom: Phantom, pad: Pad, gui: bool = False):
        self.phantom = phantom
        self.pad = pad
        self.sim = ArmSim(model, gui=gui)
        table = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.4, 0.5, 0.01], rgbaColor=TABLE_COLOUR_RGBA,
                                    physicsClientId=self.sim.client)
        p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=table, basePosition=[0.45, 0.0, -0.0101],
                          physicsClientId=self.sim.client)
        self.phantom_body = phantom.add_to_pybullet(self.sim.client)
        self.contact: ContactPatch = no_contact(pad, np.eye(3))

    def scan_phantom(self, camera: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
        """Lift the wrist camera above the phantom, take one depth picture, and return to the
        configuration the arm had; returns the phantom's cloud (points, normals; world)."""
        q_start, _ = self.sim.state()
        model = self.sim.model
        _, pad_rotation = model.tool_pose(q_start)
        eye = self.phantom.position_m + [0.0, 0.0, self.phantom.top_z_m + camera.scan_height_m]
        offset = pad_rotation @ np.array(camera.mount_offset_m)
        q_scan = model.inverse_kinematics(eye - offset, pad_rotation, q_start)
        self.sim.reset(q_scan)
        try:
            look_at = eye + pad_rotation[:, 2]  # along the pad's z axis, i.e. down
            return capture_cloud(self.sim.client, eye, look_at, camera, ignore_bodies=(self.sim.body,))
        finally:
            self.sim.reset(q_start)

    def observe(self) -> ArmState:
        return self.sim.observe()

    def apply(self, state: ArmState, command: np.ndarray) -> ContactPatch:
        """One physics tick under ``command`` (N·m, without gravity), the phantom's contact wrench
        acting through the pad Jacobian; returns that contact."""
        self.contact = contact_patch(self.phantom, self.pad, state.position, state.rotation,
                                     state.twist[:3], state.twist[3:])
        self.sim.step(state, command, state.jacobian.T @ self.contact.wrench)
        return self.contact
