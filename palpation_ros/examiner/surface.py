"""The phantom's top surface as the wrist camera saw it: height, normal and extent from its point cloud.

The examiner plans on this, not on the phantom's definition (the definition is the ground truth
that scores it). The cloud (``FollowerArm.scan_phantom``: points and normals, world) is taken into
the phantom's frame, the registration the graph's tf gives (``frame_position_m``, ``frame_rotation``);
its z is then the height over the table the phantom stands on, the silicone's thickness.

- **Height and normal** on a ``resolution_m`` lattice: at each node, a least-squares plane
  z = a + b·x + c·y through the cloud points within ``fit_radius_m`` (inverse-distance weights of
  a cone, so the nearest count most); height a, normal (−b, −c, 1) normalised. A local plane and not
  a nearest point: the cloud is voxel-downsampled (2 mm), and on a dome's flank a nearest point is
  a voxel's centroid up to 1 mm off in height. Between nodes, bilinear, as ``Phantom.sample_fields``.
- **Extent**: the nodes with at least ``min_points`` cloud points within ``fit_radius_m`` and a
  cloud point within ``max_gap_m`` (a voxel and a half: no gaps inside the cloud), less the
  ``edge_band_m`` along its rim: those reach a gap beyond the cloud's last points, which lie at the
  edge (on a block, with the camera's registration corrected, a 1 mm band leaves none of the top
  outside the face and 0.9 mm of its rim out).
- **Top surface**: what is raised ``raised_m`` or more above the flat base around it (a dome's cap,
  not its rim); a surface with no such step (a block's face) is all top. The lowest level is the
  ``BASE_PERCENTILE`` of the heights.

``sample_fields``, ``on_top``, ``inside``, ``surface_area_factor``, ``size_m``, ``top_half_extent_m``,
``to_phantom`` and ``rotation``/``position_m`` answer as ``Phantom``'s do, so what plans or maps on a
phantom (``learning.surface``, ``control.modes.surface_following``, the examination's grid) can be
given this surface instead. Its stiffness row is NaN: the camera sees no stiffness.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from palpation_ros.phantoms.phantom import Layer, bilinear

BASE_PERCENTILE = 2.0
FIT_NEIGHBOURS = 32  # at most this many points per plane fit (a 4 mm disc of a 2 mm voxel cloud holds ~13)
# Silicone the camera cannot see: the map's profiles need a modulus, and for one layer its value
# cancels in every ratio the map forms (pressures scale with it), so a nominal one stands in.
NOMINAL_MODULUS_PA = 50000.0


class SurveyedSurface:
    """The top surface of the cloud ``points_world``/``normals_world`` (N, 3) in the phantom frame."""

    def __init__(self, points_world: np.ndarray, frame_position_m: np.ndarray, frame_rotation: np.ndarray,
                 resolution_m: float, fit_radius_m: float, min_points: int, max_gap_m: float, edge_band_m: float,
                 raised_m: float, name: str = "surveyed"):
        points_world = np.asarray(points_world, float)
        if points_world.ndim != 2 or points_world.shape[1] != 3 or len(points_world) < min_points:
            raise ValueError(f"the cloud must be (N >= {min_points}, 3) points, got {points_world.shape}")
        if not np.isfinite(points_world).all():
            raise ValueError("the cloud has non-finite points")
        self.name = name
        self.position_m = np.asarray(frame_position_m, float)
        self.rotation = np.asarray(frame_rotation, float)
        self.resolution_m = float(resolution_m)
        self.points_m = self.to_phantom(points_world)
        lo = self.points_m[:, :2].min(axis=0) - resolution_m
        hi = self.points_m[:, :2].max(axis=0) + resolution_m
        # The lattice symmetric about the frame's origin, as a phantom's grid is (size_m: its footprint).
        half = np.ceil(np.maximum(np.abs(lo), np.abs(hi)) / resolution_m) * resolution_m
        self.grid_x = np.arange(-half[0], half[0] + 1e-9, resolution_m)
        self.grid_y = np.arange(-half[1], half[1] + 1e-9, resolution_m)
        gx, gy = np.meshgrid(self.grid_x, self.grid_y, indexing="ij")
        height, normal, inside = _plane_fits(self.points_m, np.c_[gx.ravel(), gy.ravel()], fit_radius_m,
                                             min_points, max_gap_m)
        shape = gx.shape
        self.height = height.reshape(shape)
        self.normal = normal.T.reshape(3, *shape)
        band = int(round(edge_band_m / resolution_m))
        self.inside_mask = (ndimage.binary_erosion(inside.reshape(shape), np.ones((2 * band + 1,) * 2, dtype=bool))
                            if band else inside.reshape(shape))
        if not self.inside_mask.any():
            raise ValueError("the cloud covers no surface (too sparse for its plane fits)")
        heights = self.height[self.inside_mask]
        self.base_height_m = float(np.percentile(heights, BASE_PERCENTILE))
        raised = self.inside_mask & (self.height >= self.base_height_m + raised_m)
        # A raised part: the largest connected one is the top (a dome's cap); none: the whole face is.
        labels, count = ndimage.label(raised)
        if count and raised.sum() < 0.98 * self.inside_mask.sum():
            sizes = ndimage.sum(raised, labels, range(1, count + 1))
            self.top_mask = ndimage.binary_fill_holes(labels == 1 + int(np.argmax(sizes)))
        else:
            self.top_mask = self.inside_mask.copy()
        top_xy = np.c_[gx[self.top_mask], gy[self.top_mask]]
        self.top_centre_m = (top_xy.min(axis=0) + top_xy.max(axis=0)) / 2
        self.top_half_extent_m = (top_xy.max(axis=0) - top_xy.min(axis=0)) / 2 + resolution_m / 2
        footprint = np.c_[gx[self.inside_mask], gy[self.inside_mask]]
        self.size_m = 2 * np.abs(footprint).max(axis=0) + resolution_m
        # One stack for bilinear lookups, the layout of Phantom.padded_fields (height −1 m off the cloud).
        fields = np.stack([np.where(self.inside_mask, self.height, -1.0), *self.normal,
                           np.full(shape, np.nan), np.where(self.inside_mask, self.height, 0.0)])
        self.padded_fields = np.ascontiguousarray(np.pad(fields, ((0, 0), (1, 1), (1, 1)), mode="edge"))
        self.padded_fields[0, [0, -1], :] = -1.0
        self.padded_fields[0, :, [0, -1]] = -1.0
        self.padded_origin_m = np.array([self.grid_x[0], self.grid_y[0]]) - resolution_m
        self.layers = [Layer(float(self.height.max()), NOMINAL_MODULUS_PA)]

    @classmethod
    def from_config(cls, points_world, frame_position_m, frame_rotation, config, name: str = "surveyed"
                    ) -> "SurveyedSurface":
        """With the ``surface_*`` values of an ``ExaminerConfig``."""
        return cls(points_world, frame_position_m, frame_rotation, config.surface_resolution_m,
                   config.surface_fit_radius_m, config.surface_min_points, config.surface_max_gap_m,
                   config.surface_edge_band_m, config.surface_raised_m, name)

    # -- frames, as Phantom's --------------------------------------------------------------------
    def to_phantom(self, points_world: np.ndarray) -> np.ndarray:
        return (np.asarray(points_world) - self.position_m) @ self.rotation

    def to_world(self, points_phantom: np.ndarray) -> np.ndarray:
        return np.asarray(points_phantom) @ self.rotation.T + self.position_m

    # -- queries, as Phantom's -------------------------------------------------------------------
    def sample_fields(self, xy_phantom: np.ndarray) -> np.ndarray:
        """(6, N) at phantom-frame points: height (m; −1 off the cloud), unit normal (x, y, z), NaN
        (no stiffness seen), thickness (m, the height over the table)."""
        fields = bilinear(self.padded_fields, self.padded_origin_m, self.resolution_m, xy_phantom)
        fields[1:4] /= np.linalg.norm(fields[1:4], axis=0)
        return fields

    def _mask_at(self, mask: np.ndarray, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, float)
        ij = np.round((xy - [self.grid_x[0], self.grid_y[0]]) / self.resolution_m).astype(int)
        valid = np.all((ij >= 0) & (ij < mask.shape), axis=-1)
        ij = np.where(valid[..., None], ij, 0)
        return valid & mask[ij[..., 0], ij[..., 1]]

    def inside(self, xy_phantom: np.ndarray) -> np.ndarray:
        """Whether phantom-frame (..., 2) points lie on the cloud's surface."""
        return self._mask_at(self.inside_mask, xy_phantom)

    def on_top(self, xy_phantom: np.ndarray) -> np.ndarray:
        """Whether phantom-frame (..., 2) points lie on the top surface (module docstring)."""
        return self._mask_at(self.top_mask, xy_phantom)

    def surface_area_factor(self, xy_phantom: np.ndarray) -> np.ndarray:
        """√(1 + |∇h|²) = 1 / n_z at phantom-frame (..., 2) points."""
        xy = np.asarray(xy_phantom, float)
        return (1.0 / self.sample_fields(xy.reshape(-1, 2))[3]).reshape(xy.shape[:-1])

    def height_at(self, xy_phantom: np.ndarray) -> np.ndarray:
        return self.sample_fields(np.atleast_2d(xy_phantom))[0]

    def pad_fits(self, xy_phantom: np.ndarray, pad_half_m: np.ndarray, along: np.ndarray) -> np.ndarray:
        """Whether a pad centred at each phantom-frame (N, 2) point, its half-size ``pad_half_m`` (x, y)
        along the phantom-frame unit direction ``along`` (its x axis), lies wholly on the top surface
        (its corners and edge midpoints, over the surface's tilt ignored)."""
        along = np.asarray(along, float) / np.linalg.norm(along)
        across = np.array([-along[1], along[0]])
        probes = np.array([[sx, sy] for sx in (-1, 0, 1) for sy in (-1, 0, 1)]) * pad_half_m
        offsets = probes[:, :1] * along + probes[:, 1:] * across                     # (9, 2)
        points = np.atleast_2d(xy_phantom)[:, None, :] + offsets[None]
        return self.on_top(points).all(axis=1)


def _plane_fits(points: np.ndarray, nodes: np.ndarray, radius_m: float, min_points: int, max_gap_m: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted local planes through ``points`` (N, 3) at ``nodes`` (M, 2): heights (M,), unit normals
    (M, 3) and whether each node is inside the cloud (module docstring)."""
    tree = cKDTree(points[:, :2])
    k = min(FIT_NEIGHBOURS, len(points))
    distance, index = tree.query(nodes, k=k, distance_upper_bound=radius_m)
    distance, index = distance.reshape(len(nodes), k), index.reshape(len(nodes), k)
    found = np.isfinite(distance)
    inside = (found.sum(axis=1) >= min_points) & (distance[:, 0] <= max_gap_m)
    weight = np.where(found, 1.0 - distance / radius_m, 0.0) + np.where(found, 1e-6, 0.0)
    neighbours = points[np.where(found, index, 0)]                          # (M, k, 3)
    dx = neighbours[..., 0] - nodes[:, None, 0]
    dy = neighbours[..., 1] - nodes[:, None, 1]
    design = np.stack([np.ones_like(dx), dx, dy], axis=-1) * np.sqrt(weight)[..., None]
    target = neighbours[..., 2] * np.sqrt(weight)
    normal_matrix = design.transpose(0, 2, 1) @ design + 1e-12 * np.eye(3)   # (M, 3, 3)
    rhs = np.einsum("mki,mk->mi", design, target)
    solution = np.zeros((len(nodes), 3))
    solution[inside] = np.linalg.solve(normal_matrix[inside], rhs[inside][..., None])[..., 0]
    normal = np.c_[-solution[:, 1], -solution[:, 2], np.ones(len(nodes))]
    return solution[:, 0], normal / np.linalg.norm(normal, axis=1, keepdims=True), inside
