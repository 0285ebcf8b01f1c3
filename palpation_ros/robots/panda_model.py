"""The Franka Panda as pinocchio sees it: kinematics, frame Jacobian and gravity of the tactile pad.

The only robot description is the Panda URDF that example-robot-data installs; PyBullet loads the same
file (``arm_sim.py``). The fingers are locked at a fixed opening, which leaves the seven arm joints,
and a ``tactile_pad`` frame is added on the left fingertip: its z axis leaves the fingertip (pointing
down when the hand points down), its x and y axes run along the taxel columns and rows.
"""
from __future__ import annotations

import copy
import dataclasses
import glob
import os
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from palpation_ros.config import check_length, from_params, param

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
# The two arms of the graph share one description (robots/description.py), so their links and joints
# carry these prefixes there and in their joint states (ROS's tf_prefix convention).
LEADER_PREFIX, FOLLOWER_PREFIX = "leader/", "follower/"
LEADER_JOINTS = tuple(LEADER_PREFIX + name for name in ARM_JOINTS)
FOLLOWER_JOINTS = tuple(FOLLOWER_PREFIX + name for name in ARM_JOINTS)
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
TOOL_FRAME = "tactile_pad"
# Franka Emika's published limits (also the URDF's 'effort' attributes): N·m.
TORQUE_LIMITS_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])

URDF_RELATIVE = "example-robot-data/robots/panda_description/urdf/panda.urdf"


def find_panda_urdf() -> Path:
    """Locate example-robot-data's Panda URDF, or say where it was looked for.

    ``$PALPATION_PANDA_URDF`` overrides the search (for a lab's own calibrated description).
    """
    override = os.environ.get("PALPATION_PANDA_URDF")
    if override:
        path = Path(override)
        if not path.is_file():
            raise FileNotFoundError(f"robot description not found: PALPATION_PANDA_URDF={override}")
        return path
    roots = [Path(p) for p in sys.path if p] + [Path(sys.prefix) / "lib"]
    for root in roots:
        candidate = root / "cmeel.prefix" / "share" / URDF_RELATIVE
        if candidate.is_file():
            return candidate
    hits = glob.glob(str(Path(sys.prefix) / "**" / "cmeel.prefix" / "share" / URDF_RELATIVE), recursive=True)
    if hits:
        return Path(hits[0])
    raise FileNotFoundError(
        "robot description not found: the Panda URDF of example-robot-data "
        f"(cmeel.prefix/share/{URDF_RELATIVE} under site-packages); install it with "
        "'pip install example-robot-data' or set PALPATION_PANDA_URDF"
    )


def urdf_package_root(urdf: Path) -> Path:
    """The directory that ``package://example-robot-data/...`` mesh URIs are relative to."""
    return urdf.parents[4]


@dataclasses.dataclass(frozen=True)
class PandaConfig:
    """Where the pad sits and how the hand is held (the ``/**`` section of a params file)."""

    finger_opening_m: float = param(0.0, "finger prismatic position at which the fingers are locked (m; 0 = closed)")
    tool_parent_frame: str = param("panda_leftfinger", "URDF frame carrying the tactile pad")
    # The fingertip face of the left finger, plus the skin.
    tool_offset_xyz_m: tuple = param((0.0, 0.0076, 0.0585), "pad origin in the parent frame (m)")
    ready_joint_positions_rad: tuple = param((0.0, 0.0, 0.0, -2.0, 0.0, 2.0, 0.785),
                                             "joint positions both arms start at (rad)")

    def __post_init__(self):
        check_length("PandaConfig", "tool_offset_xyz_m", self.tool_offset_xyz_m, 3)
        check_length("PandaConfig", "ready_joint_positions_rad", self.ready_joint_positions_rad, 7)
        if not 0.0 <= self.finger_opening_m <= 0.04:
            raise ValueError(f"PandaConfig: finger_opening_m must be in [0, 0.04] m, got {self.finger_opening_m}")

    @classmethod
    def from_params(cls, params: dict) -> "PandaConfig":
        return from_params(cls, params, "robot parameters")


class PandaModel:
    """Pinocchio model of the seven arm joints with the pad frame, and the pinocchio data its queries use.

    As in pinocchio, ``model`` (built once from the URDF, never changed) and ``data`` (the scratch
    every query writes) are apart: ``with_own_data()`` is this arm's model with a data of its own, for
    a second user in the same process (the follower's estimate of the leader's pad height), without
    building the model again. Every query takes the joint positions explicitly: there is no hidden
    robot state here.
    """

    def __init__(self, config: PandaConfig = PandaConfig(), urdf: Path | None = None):
        self.config = config
        self.urdf = Path(urdf) if urdf is not None else find_panda_urdf()
        if not self.urdf.is_file():
            raise FileNotFoundError(f"robot description not found: {self.urdf}")
        full = pin.buildModelFromUrdf(str(self.urdf))
        locked = [full.getJointId(name) for name in FINGER_JOINTS]
        q_full = pin.neutral(full)
        for jid in locked:
            q_full[full.joints[jid].idx_q] = config.finger_opening_m
        self.model = pin.buildReducedModel(full, locked, q_full)
        if not self.model.existFrame(config.tool_parent_frame):
            raise ValueError(f"tool_parent_frame '{config.tool_parent_frame}' is not a frame of {self.urdf}")
        parent = self.model.frames[self.model.getFrameId(config.tool_parent_frame)]
        offset = pin.SE3(np.eye(3), np.array(config.tool_offset_xyz_m, dtype=float))
        self.tool_frame_id = self.model.addFrame(
            pin.Frame(TOOL_FRAME, parent.parentJoint, self.model.getFrameId(config.tool_parent_frame),
                      parent.placement * offset, pin.FrameType.OP_FRAME))
        self.data = self.model.createData()
        self.lower_limits = self.model.lowerPositionLimit.copy()
        self.upper_limits = self.model.upperPositionLimit.copy()
        self.velocity_limits = self.model.velocityLimit.copy()
        self.ready_q = np.array(config.ready_joint_positions_rad, dtype=float)

    def with_own_data(self) -> "PandaModel":
        """The same model (shared, read only) with a new pinocchio data: its queries leave this one's alone."""
        other = copy.copy(self)
        other.data = self.model.createData()
        return other

    @property
    def nq(self) -> int:
        return self.model.nq

    def tool_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pad position (m, world) and rotation matrix (pad axes in world) at joint positions q."""
        pin.framesForwardKinematics(self.model, self.data, q)
        placement = self.data.oMf[self.tool_frame_id]
        return placement.translation.copy(), placement.rotation.copy()

    def pad_height_m(self, q: np.ndarray) -> float:
        """The pad's height (world z, m) at joint positions q."""
        return float(self.tool_pose(q)[0][2])

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """6×7 Jacobian of the pad frame, linear rows first, in world-aligned axes at the pad origin."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Joint torques (N·m) that hold the arm still against gravity at q."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def kinematics(self, q: np.ndarray, dq: np.ndarray):
        """Pad position, rotation, 6×7 Jacobian and twist (v, ω in world axes) in one pass."""
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        placement = self.data.oMf[self.tool_frame_id]
        return placement.translation.copy(), placement.rotation.copy(), jac, jac @ dq

    def inverse_kinematics(self, position: np.ndarray, rotation: np.ndarray, q_start: np.ndarray,
                           iterations: int = 200, tolerance: float = 1e-6) -> np.ndarray:
        """Joint positions putting the pad at (position, rotation): damped least squares from q_start.

        Raises ValueError if the pose is not reached within 1e-4 m / 1e-3 rad (out of reach).
        """
        target = pin.SE3(np.asarray(rotation, float), np.asarray(position, float))
        q = np.array(q_start, dtype=float)
        for _ in range(iterations):
            pin.framesForwardKinematics(self.model, self.data, q)
            current = self.data.oMf[self.tool_frame_id]
            # Error in world-aligned axes at the pad: translation and the rotation vector.
            err = np.concatenate([target.translation - current.translation,
                                  pin.log3(target.rotation @ current.rotation.T)])
            if np.linalg.norm(err) < tolerance:
                break
            jac = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
            dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), err)
            q = np.clip(q + dq, self.lower_limits, self.upper_limits)
        pos, rot = self.tool_pose(q)
        if np.linalg.norm(pos - position) > 1e-4 or np.linalg.norm(pin.log3(rotation @ rot.T)) > 1e-3:
            raise ValueError(f"inverse kinematics: pad pose {np.round(position, 4).tolist()} is out of reach")
        return q
