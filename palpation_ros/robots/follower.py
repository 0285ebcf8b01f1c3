"""The follower arm: a Panda that mirrors the leader's joints (Eq. 1) and presses on the phantom.

Its world holds the phantom. Contact is the elastic model of ``phantoms/contact.py``: the pad's
contact wrench acts on the arm through the pad Jacobian, and it is what ``/follower/contact_wrench``
reports (the force the phantom exerts on the pad, world axes).
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from palpation_ros.control.cartesian import CartesianGains, cartesian_tracking_torque
from palpation_ros.control.teleop import FollowerGains, follower_pd_torque, hold_torque
from palpation_ros.phantoms.contact import ContactPatch, Pad, contact_patch, no_contact
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.arm_sim import ArmSim, ArmState
from palpation_ros.robots.panda_model import PandaModel
from palpation_ros.sensors.depth_camera import CameraConfig, capture_cloud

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

    def step(self, state: ArmState, q_leader: np.ndarray, dq_leader: np.ndarray) -> ContactPatch:
        """One teleoperation tick: PD toward the leader's joints, with the phantom pushing back."""
        return self._step(state, follower_pd_torque(q_leader, dq_leader, state.q, state.dq, self.kp, self.kd))

    def follow_pose(self, state: ArmState, position_m: np.ndarray, rotation: np.ndarray, velocity_m_per_s: np.ndarray,
                    angular_velocity_rad_per_s: np.ndarray, gains: CartesianGains) -> ContactPatch:
        """One tick of Cartesian tracking of a pad target (world): replay and track modes."""
        return self._step(state, cartesian_tracking_torque(state, position_m, velocity_m_per_s, rotation,
                                                           angular_velocity_rad_per_s, self.sim.model.ready_q, gains))

    def hold(self, state: ArmState) -> ContactPatch:
        """One tick of the safe hold (stale leader): gravity compensation and damping only."""
        return self._step(state, hold_torque(state.dq, self.hold_damping))

    def _step(self, state: ArmState, command: np.ndarray) -> ContactPatch:
        self.contact = contact_patch(self.phantom, self.pad, state.position, state.rotation,
                                     state.twist[:3], state.twist[3:])
        self.sim.step(state, command, state.jacobian.T @ self.contact.wrench)
        return self.contact
