"""Rotation helpers shared across the project (angles in rad, rotations as 3×3 matrices, world axes).

Convention: R = Rz(yaw)·Ry(pitch)·Rx(roll), i.e. roll about world x first, then pitch, then yaw.
"""
from __future__ import annotations

import math

import numpy as np

_WORLD_X = np.array([1.0, 0.0, 0.0])
_WORLD_Y = np.array([0.0, 1.0, 0.0])
_EYE = np.eye(3)
_FLIP_YZ = np.diag([1.0, -1.0, -1.0])  # rotate a frame by π about its own x axis


def as_finite(name: str, value, shape: tuple) -> np.ndarray:
    """``value`` as a float array of ``shape``, or a ValueError naming ``name`` (shape, NaN/Inf).

    The one input check of the control laws: a NaN reaching a torque command would fling the arm.
    """
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    # The sum is NaN/Inf exactly when an entry is (or finite entries overflow, which is no torque
    # either); one reduction, cheaper than np.isfinite(arr).all() on the 1 kHz path.
    if not math.isfinite(arr.sum()):
        raise ValueError(f"{name} contains NaN/Inf")
    return arr


def rpy_from_matrix(rotation) -> np.ndarray:
    """(roll, pitch, yaw) in rad of a rotation matrix R = Rz(yaw)·Ry(pitch)·Rx(roll).

    Scalar math rather than pinocchio's matrixToRpy: it runs in the wall's 1 kHz loop, where the
    numpy-to-Eigen conversion costs more than the angles.
    """
    R = as_finite("rotation", rotation, (3, 3))
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    if np.abs(R.T @ R - _EYE).max() > 1e-5 or a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0:
        raise ValueError("rotation is not a rotation matrix (orthonormal, det +1)")
    return np.array([math.atan2(h, i), math.atan2(-g, math.hypot(a, d)), math.atan2(d, a)])


def wrap_angle(angle):
    """Angle(s) in rad wrapped to (-π, π]."""
    a = np.asarray(angle, dtype=float)
    wrapped = a - 2.0 * math.pi * np.ceil((a - math.pi) / (2.0 * math.pi))
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def _unit(name: str, vector) -> np.ndarray:
    v = as_finite(name, vector, (3,))
    norm = np.linalg.norm(v)
    if norm < 1e-12:
        raise ValueError(f"{name} has zero length")
    return v / norm


def surface_frame(normal, x_hint=(1.0, 0.0, 0.0)) -> np.ndarray:
    """Rotation whose z axis is the unit ``normal`` and whose x axis is ``x_hint`` in the tangent plane.

    If ``x_hint`` is parallel to the normal, world y is used instead (world x if the normal is along y).
    """
    z = _unit("normal", normal)
    for hint in (_unit("x_hint", x_hint), _WORLD_Y, _WORLD_X):
        x = hint - (hint @ z) * z
        norm = np.linalg.norm(x)
        if norm > 1e-6:
            break
    x /= norm
    return np.column_stack([x, np.cross(z, x), z])


def approach_frame(normal, x_hint=(1.0, 0.0, 0.0)) -> np.ndarray:
    """Pad pose pressing along -normal: z = -normal, x as in ``surface_frame``, y = z × x.

    For a flat surface (normal +z) this is diag(1, -1, -1), the pad pointing straight down.
    """
    return surface_frame(normal, x_hint) @ _FLIP_YZ


def quaternion_from_matrix(rotation) -> np.ndarray:
    """Unit quaternion (x, y, z, w), the ROS order, of a rotation matrix."""
    R = np.asarray(rotation, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i], q[j], q[k] = 0.25 * s, (R[j, i] + R[i, j]) / s, (R[k, i] + R[i, k]) / s
    return np.array(q)


def matrix_from_quaternion(quaternion) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w); normalised, a zero or non-finite one is refused."""
    x, y, z, w = as_finite("quaternion", quaternion, (4,))
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < 1e-9:
        raise ValueError("quaternion has zero length")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
