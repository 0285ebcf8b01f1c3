"""Force-feedback virtual wall of seed 000 (Eq. 3-4), rendered on the leader through Eq. 2.

The phantom is a point cloud with outward normals in world coordinates. Near it (nearest point closer
than ``activation_distance_m``) the wall pushes the pad up along world +z with the Eq. 4 spring and
turns it toward the approach pose of the nearest point, so the operator feels the surface and its
normal without seeing them. Like the seed, the wall's z axis is world z, whatever the local slope.
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import open3d as o3d

from palpation_ros.config import check_positive, from_params, param
from palpation_ros.control.teleop import gain_tuple
from palpation_ros.geometry import approach_frame, as_finite, rpy_from_matrix, wrap_angle


@dataclasses.dataclass(frozen=True)
class WallConfig:
    """Eq. 4 spring, rotation gains and activation (the ``wall_model`` section of a params file)."""

    # Stiffer than the released 30 N/m and 300 N so that a 10 N push stops within delta_z + 3 mm.
    k1_n_per_m: float = param(200.0, "Eq. 4 spring within delta_z of the surface (N/m)")
    k2_n: float = param(5000.0, "Eq. 4 exponential gain below delta_z (N)")
    # The released script's: 5 mm.
    delta_z_m: float = param(0.003, "Eq. 4 easily deformed depth (m)")
    rotation_gains_nm_per_rad: tuple = param((3.0, 3.0, 0.1), "torque per rad of roll, pitch, yaw error to the "
                                                              "surface (N·m/rad)")
    # As released (30°).
    max_orientation_error_rad: float = param(0.5236, "orientation errors above this are ignored (rad)")
    activation_distance_m: float = param(0.02, "feedback only when the nearest cloud point is closer (m)")
    neighbours: int = param(1000, "z_ref is the mean z of this many nearest cloud points")
    zref_refresh_m: float = param(0.001, "re-query the neighbours after the pad moved this far (m)")

    def __post_init__(self):
        check_positive("WallConfig", k1_n_per_m=self.k1_n_per_m, k2_n=self.k2_n, delta_z_m=self.delta_z_m,
                       max_orientation_error_rad=self.max_orientation_error_rad,
                       activation_distance_m=self.activation_distance_m, zref_refresh_m=self.zref_refresh_m)
        object.__setattr__(self, "rotation_gains_nm_per_rad",
                           gain_tuple("WallConfig", "rotation_gains_nm_per_rad", self.rotation_gains_nm_per_rad, 3))
        if isinstance(self.neighbours, bool) or not isinstance(self.neighbours, int) or self.neighbours < 1:
            raise ValueError(f"WallConfig: neighbours must be an integer >= 1, got {self.neighbours!r}")

    @classmethod
    def from_params(cls, params: dict) -> "WallConfig":
        return from_params(cls, params, "wall_model parameters")


def wall_normal_force(z: float, z_ref: float, k1: float, k2: float, delta_z: float) -> float:
    """Eq. 4: the wall's normal force in N for a pad at height z (m) over a surface at z_ref (m).

    0 above z_ref; the spring k1 (N/m) within delta_z (m) below it; below that k1·δz plus the
    exponential k2·(e^{depth beyond δz in m} − 1) (k2 in N). Continuous at both breakpoints.
    """
    if not (math.isfinite(z) and math.isfinite(z_ref)):
        raise ValueError(f"wall_normal_force: z and z_ref must be finite, got z={z}, z_ref={z_ref}")
    if z > z_ref:
        return 0.0
    if z > z_ref - delta_z:
        return k1 * abs(z - z_ref)
    return k1 * abs(delta_z) + k2 * math.expm1(abs(z - (z_ref - delta_z)))


def wall_torque(rotation_pad, rotation_reference, gains, max_error: float) -> np.ndarray:
    """Seed's orientation law: torque (N·m, about world axes) = −gains ⊙ wrap(rpy(pad) − rpy(reference)).

    An axis whose |error| exceeds ``max_error`` (rad) gets no torque, as in the released script. The
    Euler-angle difference is the seed's law: it matches a rotation error about world axes only for
    small errors near a level reference, and breaks down near pitch = ±90° (gimbal lock).
    """
    return euler_torque(rpy_from_matrix(rotation_pad), rpy_from_matrix(rotation_reference),
                        as_finite("gains", gains, (3,)), max_error)


def euler_torque(rpy_pad: np.ndarray, rpy_reference: np.ndarray, gains: np.ndarray, max_error: float) -> np.ndarray:
    """``wall_torque`` from the Euler angles (rad) themselves, for callers that cache the reference's."""
    error = wrap_angle(rpy_pad - rpy_reference)
    return np.where(np.abs(error) > max_error, 0.0, -gains * error)


class WallFeedback(NamedTuple):
    """One wall evaluation: ``wrench`` [Fx, Fy, Fz, Tx, Ty, Tz] (N, N·m, world axes at the pad)."""

    wrench: np.ndarray
    active: bool  # nearest cloud point closer than activation_distance_m
    distance_m: float  # pad origin to the nearest cloud point
    z_ref: float | None  # surface height used by Eq. 4 (m); None when inactive


class VirtualWall:
    """The Eq. 3-4 wall over a phantom cloud: ``points``, ``normals`` (N, 3), world, normals outward.

    One deliberate deviation from the seed: z_ref (mean z of the ``neighbours`` nearest points, a
    ~0.5-1 ms query, too slow for a 1 kHz loop) is cached and re-queried only once the pad has moved
    more than ``zref_refresh_m`` from where it was computed, so z_ref lags by at most that distance.
    The cache makes an instance stateful: use one per control loop.
    """

    def __init__(self, points, normals, config: WallConfig = WallConfig()):
        points = np.asarray(points, dtype=float)
        normals = np.asarray(normals, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"VirtualWall: points must have shape (N, 3), got {points.shape}")
        if len(points) == 0:
            raise ValueError("VirtualWall: the point cloud is empty")
        if normals.shape != points.shape:
            raise ValueError(f"VirtualWall: normals {normals.shape} must match points {points.shape}")
        if not (np.isfinite(points).all() and np.isfinite(normals).all()):
            raise ValueError("VirtualWall: points or normals contain NaN/Inf")
        lengths = np.linalg.norm(normals, axis=1)
        if (lengths < 1e-9).any():
            raise ValueError(f"VirtualWall: {(lengths < 1e-9).sum()} normals have zero length")
        self.config = config
        self.points = points
        self.normals = normals / lengths[:, None]
        self._tree = o3d.geometry.KDTreeFlann(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)))
        self._neighbours = min(config.neighbours, len(points))
        self._zref_position: np.ndarray | None = None  # where the cached z_ref was computed
        self._zref = 0.0
        self._reference_rpy: dict[int, np.ndarray] = {}  # nearest-point index -> its approach frame's rpy
        self._gains = np.array(config.rotation_gains_nm_per_rad)

    def _z_ref(self, position: np.ndarray) -> float:
        if self._zref_position is None or math.dist(position, self._zref_position) > self.config.zref_refresh_m:
            _, idx, _ = self._tree.search_knn_vector_3d(position, self._neighbours)
            self._zref = float(self.points[np.asarray(idx), 2].mean())
            self._zref_position = position.copy()
        return self._zref

    def _reference(self, index: int) -> np.ndarray:
        if index not in self._reference_rpy:
            self._reference_rpy[index] = rpy_from_matrix(approach_frame(self.normals[index]))
        return self._reference_rpy[index]

    def wrench(self, position, rotation) -> WallFeedback:
        """Feedback for the pad at ``position`` (m, world) with ``rotation`` (pad axes in world)."""
        position = as_finite("position", position, (3,))
        rotation = as_finite("rotation", rotation, (3, 3))
        _, idx, dist2 = self._tree.search_knn_vector_3d(position, 1)
        distance = math.sqrt(dist2[0])
        if distance >= self.config.activation_distance_m:
            return WallFeedback(np.zeros(6), False, distance, None)
        cfg = self.config
        z_ref = self._z_ref(position)
        wrench = np.zeros(6)
        wrench[2] = wall_normal_force(position[2], z_ref, cfg.k1_n_per_m, cfg.k2_n, cfg.delta_z_m)
        wrench[3:] = euler_torque(rpy_from_matrix(rotation), self._reference(idx[0]), self._gains,
                                  cfg.max_orientation_error_rad)
        return WallFeedback(wrench, True, distance, z_ref)
