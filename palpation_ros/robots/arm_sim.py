"""One Panda in its own PyBullet client, torque-controlled the way Franka's effort interface is.

The caller commands joint torques *without* gravity; this class adds the model-based gravity
compensation of ``PandaModel`` underneath (as libfranka and franka_gazebo do), clips the total motor
torque to Franka's limits, pushes back near the joint limits, and steps the physics by one tick.
PyBullet's default velocity motors are switched off so that torque is the only actuation.
"""
from __future__ import annotations

import math
import os
from typing import NamedTuple

import numpy as np
import pybullet as p

from palpation_ros.robots.panda_model import (ARM_JOINTS, FINGER_JOINTS, TORQUE_LIMITS_NM, PandaModel,
                                              urdf_package_root)

# Within this distance of a joint limit a spring-damper pushes back, like Franka's joint-limit reflex
# but soft; PyBullet's own limit constraint is the hard stop behind it.
LIMIT_MARGIN_RAD = 0.05
LIMIT_STIFFNESS_NM_PER_RAD = 200.0
LIMIT_DAMPING_NMS_PER_RAD = 5.0


class ArmState(NamedTuple):
    """What an arm measures at one tick: joints (rad, rad/s) and its pad frame (world)."""

    q: np.ndarray
    dq: np.ndarray
    position: np.ndarray   # pad origin, m
    rotation: np.ndarray   # pad axes in world
    jacobian: np.ndarray   # 6×7, world-aligned, linear rows first
    twist: np.ndarray      # pad (v m/s, ω rad/s) in world axes


class UnsafeCommandError(ValueError):
    """A torque command that must not reach the arm (NaN, Inf or the wrong shape)."""


def check_torque(name: str, tau: np.ndarray, n: int) -> np.ndarray:
    """Return tau as a float array, or raise UnsafeCommandError naming what is wrong with it."""
    tau = np.asarray(tau, dtype=float)
    if tau.shape != (n,):
        raise UnsafeCommandError(f"{name}: expected {n} joint torques, got shape {tau.shape}")
    if not math.isfinite(tau.sum()):  # NaN/Inf anywhere; np.isfinite below only names the joints
        bad = ~np.isfinite(tau)
        joints = ", ".join(ARM_JOINTS[i] for i in np.flatnonzero(bad)) or "their sum (overflow)"
        raise UnsafeCommandError(f"{name}: non-finite torque (NaN/Inf) for {joints}; not applied")
    return tau


class ArmSim:
    """A torque-controlled Panda stepped at a fixed tick (default 1 ms) in a PyBullet client."""

    def __init__(self, model: PandaModel, timestep_s: float = 0.001, gui: bool = False):
        self.model = model
        self.timestep_s = timestep_s
        if gui and not os.environ.get("DISPLAY"):
            raise ValueError("--gui needs a display (DISPLAY is not set); snapshots work headless")
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        p.setAdditionalSearchPath(str(urdf_package_root(model.urdf)), physicsClientId=self.client)
        p.setGravity(0.0, 0.0, -9.81, physicsClientId=self.client)
        p.setPhysicsEngineParameter(fixedTimeStep=timestep_s, numSubSteps=0, physicsClientId=self.client)
        self.body = p.loadURDF(str(model.urdf), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                               physicsClientId=self.client)
        names = {p.getJointInfo(self.body, j, physicsClientId=self.client)[1].decode(): j
                 for j in range(p.getNumJoints(self.body, physicsClientId=self.client))}
        links = {p.getJointInfo(self.body, j, physicsClientId=self.client)[12].decode(): j
                 for j in range(p.getNumJoints(self.body, physicsClientId=self.client))}
        self.arm_joints = [names[n] for n in ARM_JOINTS]
        self.finger_joints = [names[n] for n in FINGER_JOINTS]
        self.link_index = links
        for j in range(-1, p.getNumJoints(self.body, physicsClientId=self.client)):
            # The URDF carries no air drag; PyBullet's default link damping would break gravity balance.
            p.changeDynamics(self.body, j, linearDamping=0.0, angularDamping=0.0, physicsClientId=self.client)
        p.setJointMotorControlArray(self.body, self.arm_joints, p.VELOCITY_CONTROL, forces=[0.0] * 7,
                                    physicsClientId=self.client)
        self.free_lower = model.lower_limits + LIMIT_MARGIN_RAD  # the range with no limit push-back
        self.free_upper = model.upper_limits - LIMIT_MARGIN_RAD
        self.time_s = 0.0
        self.last_motor_torque = np.zeros(7)
        self.reset(model.ready_q)

    def reset(self, q: np.ndarray, dq: np.ndarray | None = None) -> None:
        q = np.asarray(q, dtype=float)
        dq = np.zeros(7) if dq is None else np.asarray(dq, dtype=float)
        for j, qi, dqi in zip(self.arm_joints, q, dq):
            p.resetJointState(self.body, j, qi, dqi, physicsClientId=self.client)
        for j in self.finger_joints:
            p.resetJointState(self.body, j, self.model.config.finger_opening_m, 0.0, physicsClientId=self.client)
        # The fingers are not part of the controlled arm: hold them where pinocchio locked them.
        p.setJointMotorControlArray(self.body, self.finger_joints, p.POSITION_CONTROL,
                                    targetPositions=[self.model.config.finger_opening_m] * 2,
                                    forces=[100.0, 100.0], physicsClientId=self.client)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions (rad) and velocities (rad/s) of the seven arm joints."""
        states = p.getJointStates(self.body, self.arm_joints, physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def observe(self) -> ArmState:
        q, dq = self.state()
        return ArmState(q, dq, *self.model.kinematics(q, dq))

    def motor_torque(self, command_nm: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Command + gravity compensation + joint-limit push-back, clipped to Franka's torque limits."""
        # How far each joint has gone into its limit margin (0 inside the free range).
        # (np.minimum/np.maximum rather than np.clip, whose Python wrapper costs more than the math.)
        excess = q - np.minimum(np.maximum(q, self.free_lower), self.free_upper)
        tau = (command_nm + self.model.gravity(q) - LIMIT_STIFFNESS_NM_PER_RAD * excess
               - LIMIT_DAMPING_NMS_PER_RAD * dq * (excess != 0.0))
        return np.minimum(np.maximum(tau, -TORQUE_LIMITS_NM), TORQUE_LIMITS_NM)

    def step(self, state: ArmState, command_nm: np.ndarray, external_nm: np.ndarray | None = None) -> np.ndarray:
        """Apply one tick of motor torque for the arm in ``state`` (the command is without gravity)
        and step the physics.

        ``external_nm`` is the joint-space image of forces from the world (contact), which no motor
        limit applies to. Returns the motor torque that was applied.
        """
        command_nm = check_torque("arm torque command", command_nm, 7)
        tau = self.motor_torque(command_nm, state.q, state.dq)
        applied = tau if external_nm is None else tau + check_torque("external joint torque", external_nm, 7)
        p.setJointMotorControlArray(self.body, self.arm_joints, p.TORQUE_CONTROL, forces=applied.tolist(),
                                    physicsClientId=self.client)
        p.stepSimulation(physicsClientId=self.client)
        self.time_s += self.timestep_s
        self.last_motor_torque = tau
        return tau

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)
