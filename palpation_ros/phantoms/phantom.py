"""Soft phantoms: geometry, stiffness field with hard inclusions, surface point cloud, PyBullet body.

A phantom is defined by a YAML file in ``config/phantoms/``. Its frame (seed 000's object frame) has
its origin at the centre of the base, x the repetition direction, y the stroke direction and z up,
and sits in the follower's world at ``pose``. Everything the physics needs is sampled once on a
regular grid in that frame:

- ``height``: the surface height (m) above the base;
- ``stiffness``: pressure per metre of indentation (Pa/m) of the soft column under each point, the
  inverse of the column's compliance Σ thickness/E through the layers;
- ``cover``: thickness (m) of that soft column, down to the base or to the top of an inclusion.

A hard inclusion shortens the soft column above it, which raises the stiffness there; an elastic
half-space spreads that stiffening over a footprint that widens with depth, modelled as a Gaussian
blur of width half the cover over the inclusion. ``contact.py`` turns these fields into pressure.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from scipy import ndimage

from palpation_ros.config import FileFormatError, check_positive, config_dir, load_yaml

PHANTOM_COLOUR_RGBA = (0.93, 0.72, 0.62, 1.0)
INCLUSION_COLOUR_RGBA = (0.55, 0.1, 0.1, 1.0)
MAX_VISUAL_VERTICES_PER_AXIS = 60  # PyBullet caps the vertices of a user-supplied mesh


class UnknownPhantomError(ValueError):
    pass


@dataclasses.dataclass(frozen=True)
class Layer:
    thickness_m: float
    youngs_modulus_pa: float


@dataclasses.dataclass(frozen=True)
class Inclusion:
    """A hard sphere; ``center_m`` is in the phantom frame, ``depth_m`` from the surface to its centre."""

    label: str
    center_m: np.ndarray
    depth_m: float
    diameter_m: float


@dataclasses.dataclass(frozen=True)
class Site:
    """A place to palpate: over an inclusion (its label, e.g. '10mm') or inclusion-free ('none')."""

    label: str
    xy_m: np.ndarray  # phantom frame

    @property
    def has_inclusion(self) -> bool:
        return self.label != "none"


def is_definition_file(name_or_path: str | Path) -> bool:
    """A phantom given by the path of its YAML definition, not by a name in config/phantoms/."""
    return Path(name_or_path).suffix in (".yaml", ".yml")


def available_phantoms() -> list[str]:
    return sorted(p.stem for p in (config_dir() / "phantoms").glob("*.yaml"))


_REQUIRED = object()


def _require(data, key: str, source: str, default=_REQUIRED):
    """``data``'s entry ``key``, a dotted path from the file's top ('shape.size_m', 'layers[0].thickness_m')."""
    *parents, name = key.split(".")
    if not isinstance(data, dict):
        raise ValueError(f"phantom file {source}: '{'.'.join(parents) or 'the file'}' must be a mapping, got {data!r}")
    if name not in data:
        if default is _REQUIRED:
            raise ValueError(f"phantom file {source}: missing '{key}'")
        return default
    return data[name]


def _number(data, key: str, source: str, default=_REQUIRED) -> float:
    value = _require(data, key, source, default)
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if not np.isfinite(number):
        raise ValueError(f"phantom file {source}: '{key}' must be a finite number, got {value!r}")
    return number


def _numbers(data, key: str, source: str, length: int) -> np.ndarray:
    value = _require(data, key, source)
    try:
        numbers = np.array(value, dtype=float)
    except (TypeError, ValueError):
        numbers = np.full(0, np.nan)
    if numbers.shape != (length,) or not np.all(np.isfinite(numbers)):
        raise ValueError(f"phantom file {source}: '{key}' must be {length} finite numbers, got {value!r}")
    return numbers


def _items(data, key: str, source: str, default=_REQUIRED) -> list:
    """A list entry of the file (null: empty)."""
    items = _require(data, key, source, default) or []
    if not isinstance(items, list):
        raise ValueError(f"phantom file {source}: '{key}' must be a list, got {items!r}")
    return items


def bilinear(padded_fields: np.ndarray, padded_origin_m: np.ndarray, resolution_m: float,
             xy: np.ndarray) -> np.ndarray:
    """(K, N) bilinear lookup at (N, 2) points of a (K, nx, ny) stack of fields on a grid whose cell
    (0, 0) sits at ``padded_origin_m``; points beyond it take the edge cells' values."""
    _, nx, ny = padded_fields.shape
    f = np.clip((np.atleast_2d(xy) - padded_origin_m) / resolution_m, 0.0, [nx - 1.000001, ny - 1.000001])
    i = f.astype(int)
    wx, wy = (f - i).T
    ix, iy = i.T
    g = padded_fields
    return ((1 - wx) * (1 - wy) * g[:, ix, iy] + wx * (1 - wy) * g[:, ix + 1, iy]
            + (1 - wx) * wy * g[:, ix, iy + 1] + wx * wy * g[:, ix + 1, iy + 1])


class Phantom:
    """A soft phantom sampled on a grid in its own frame; see the module docstring for the fields."""

    def __init__(self, name: str, definition: dict, source: str = "<dict>"):
        self.name = name
        self.description = definition.get("description", "")
        pose = _require(definition, "pose", source)
        self.position_m = _numbers(pose, "pose.position_m", source, 3)
        self.yaw_rad = _number(pose, "pose.yaw_rad", source, 0.0)
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        self.rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # phantom axes in world
        shape = _require(definition, "shape", source)
        self.kind = _require(shape, "shape.kind", source)
        if self.kind not in ("block", "dome"):
            raise ValueError(f"phantom file {source}: shape.kind must be 'block' or 'dome', got '{self.kind}'")
        self.size_m = _numbers(shape, "shape.size_m", source, 2)
        self.base_thickness_m = _number(shape, "shape.thickness_m", source)
        self.dome_radius_m = _number(shape, "shape.dome_radius_m", source, 0.0)
        self.dome_height_m = _number(shape, "shape.dome_height_m", source, 0.0)
        self.layers = [Layer(_number(l, f"layers[{i}].thickness_m", source),
                             _number(l, f"layers[{i}].youngs_modulus_pa", source))
                       for i, l in enumerate(_items(definition, "layers", source))]
        if not self.layers or any(l.thickness_m <= 0 or l.youngs_modulus_pa <= 0 for l in self.layers):
            raise ValueError(f"phantom file {source}: layers need positive thickness_m and youngs_modulus_pa")
        self.friction_coefficient = _number(definition, "friction_coefficient", source, 0.3)
        self.resolution_m = _number(definition, "grid_resolution_m", source, 0.001)
        self.cloud_spacing_m = _number(definition, "cloud_spacing_m", source, 0.002)
        check_positive(f"phantom file {source}", size_m=float(self.size_m.min()),
                       thickness_m=self.base_thickness_m, grid_resolution_m=self.resolution_m,
                       cloud_spacing_m=self.cloud_spacing_m, **({"dome_radius_m": self.dome_radius_m}
                                                                if self.kind == "dome" else {}))

        half = self.size_m / 2
        self.grid_x = np.arange(-half[0], half[0] + 1e-9, self.resolution_m)
        self.grid_y = np.arange(-half[1], half[1] + 1e-9, self.resolution_m)
        gx, gy = np.meshgrid(self.grid_x, self.grid_y, indexing="ij")
        self.height = self._surface_height(gx, gy)

        self.inclusions = []
        for i, item in enumerate(_items(definition, "inclusions", source, [])):
            key = f"inclusions[{i}]"
            label = str(_require(item, f"{key}.label", source))
            xy = _numbers(item, f"{key}.center_xy_m", source, 2)
            depth, diameter = _number(item, f"{key}.depth_m", source), _number(item, f"{key}.diameter_m", source)
            self._check_inside(xy, source, f"inclusion '{label}'")
            surface = float(self._surface_height(xy[0], xy[1]))
            if depth <= diameter / 2 or depth + diameter / 2 >= surface:
                raise ValueError(f"phantom file {source}: inclusion '{label}' at depth {depth} m "
                                 f"with diameter {diameter} m does not fit inside the silicone")
            self.inclusions.append(Inclusion(label, np.array([xy[0], xy[1], surface - depth]), depth, diameter))
        self.sites = [Site(inc.label, inc.center_m[:2].copy()) for inc in self.inclusions]
        for i, item in enumerate(_items(definition, "free_sites", source, [])):
            xy = _numbers(item, f"free_sites[{i}].center_xy_m", source, 2)
            self._check_inside(xy, source, "free site")
            self.sites.append(Site(str(_require(item, f"free_sites[{i}].label", source, "none")), xy))
        self.stiffness, self.cover = self._stiffness_field(gx, gy)
        hx, hy = np.gradient(self.height, self.resolution_m)
        normal = np.stack([-hx, -hy, np.ones_like(hx)])
        self.normal = normal / np.linalg.norm(normal, axis=0)
        # One stack for a single bilinear lookup per contact query, padded with a ring of cells whose
        # surface is below the base, so that points off the footprint never touch.
        fields = np.stack([self.height, self.normal[0], self.normal[1], self.normal[2],
                           self.stiffness * self.cover / 3.0, self.cover])
        fields = np.pad(fields, ((0, 0), (1, 1), (1, 1)), mode="edge")
        fields[0, [0, -1], :] = -1.0
        fields[0, :, [0, -1]] = -1.0
        self.padded_fields = np.ascontiguousarray(fields)
        self.padded_origin_m = np.array([self.grid_x[0], self.grid_y[0]]) - self.resolution_m

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def load(cls, name_or_path: str | Path) -> "Phantom":
        """A phantom by name (a file in config/phantoms/) or by the path of a YAML definition."""
        path = Path(name_or_path)
        if not is_definition_file(path):
            path = config_dir() / "phantoms" / f"{name_or_path}.yaml"
            if not path.is_file():
                raise UnknownPhantomError(
                    f"unknown phantom '{name_or_path}'; available: {', '.join(available_phantoms())}")
        elif not path.is_file():
            raise UnknownPhantomError(f"phantom file not found: {path}")
        definition = load_yaml(path)
        if not isinstance(definition, dict):
            raise FileFormatError(f"phantom file {path}: expected a mapping of pose, shape, layers, ..., "
                                  f"got {type(definition).__name__}")
        return cls(path.stem, definition, str(path))

    def _check_inside(self, xy, source, what):
        if np.any(np.abs(xy) >= self.size_m / 2):
            raise ValueError(f"phantom file {source}: {what} at {xy.tolist()} m lies outside the "
                             f"{self.size_m.tolist()} m footprint")

    def _surface_height(self, x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        height = np.full(np.broadcast(x, y).shape, self.base_thickness_m)
        if self.kind == "dome":
            r2 = (x ** 2 + y ** 2) / self.dome_radius_m ** 2
            height = height + self.dome_height_m * np.clip(1.0 - r2, 0.0, None) ** 2
        return height

    def _column_compliance(self, depth_m: np.ndarray) -> np.ndarray:
        """Σ thickness/E (m/Pa) of the silicone from the surface down to ``depth_m``."""
        compliance = np.zeros_like(depth_m)
        top = 0.0
        for i, layer in enumerate(self.layers):
            span = np.inf if i == len(self.layers) - 1 else layer.thickness_m
            compliance += np.clip(depth_m - top, 0.0, span) / layer.youngs_modulus_pa
            top += layer.thickness_m
        return compliance

    def _stiffness_field(self, gx, gy):
        stiffness = 1.0 / self._column_compliance(self.height)
        cover = self.height.copy()
        for inc in self.inclusions:
            radius = inc.diameter_m / 2
            rho2 = (gx - inc.center_m[0]) ** 2 + (gy - inc.center_m[1]) ** 2
            over = rho2 < radius ** 2
            sphere_top = inc.center_m[2] + np.sqrt(np.clip(radius ** 2 - rho2, 0.0, None))
            column = np.where(over, self.height - sphere_top, self.height)
            sharp_gain = 1.0 / self._column_compliance(column) - 1.0 / self._column_compliance(self.height)
            sigma_cells = max(0.5 * (inc.depth_m - radius), self.resolution_m) / self.resolution_m
            stiffness += ndimage.gaussian_filter(sharp_gain, sigma_cells, mode="nearest")
            cover -= ndimage.gaussian_filter(self.height - column, sigma_cells, mode="nearest")
        return stiffness, cover

    # -- frames ----------------------------------------------------------------------------------
    def to_phantom(self, points_world: np.ndarray) -> np.ndarray:
        return (np.asarray(points_world) - self.position_m) @ self.rotation

    def to_world(self, points_phantom: np.ndarray) -> np.ndarray:
        return np.asarray(points_phantom) @ self.rotation.T + self.position_m

    @property
    def top_half_extent_m(self) -> np.ndarray:
        """(x, y) half-extent (m) of the top surface, the part meant to be palpated: a block's whole
        face; a dome's cap (radius ``dome_radius_m``), not the flat base around it."""
        if self.kind == "dome":
            return np.minimum(np.full(2, self.dome_radius_m), self.size_m / 2)
        return self.size_m / 2

    def on_top(self, xy_phantom: np.ndarray) -> np.ndarray:
        """Whether phantom-frame (..., 2) points lie over the top surface (see ``top_half_extent_m``)."""
        xy = np.asarray(xy_phantom, float)
        if self.kind == "dome":
            return self.inside(xy) & (np.hypot(xy[..., 0], xy[..., 1]) < self.dome_radius_m)
        return self.inside(xy)

    def surface_area_factor(self, xy_phantom: np.ndarray) -> np.ndarray:
        """Surface area over base area, √(1 + |∇h|²) = 1 / n_z, at phantom-frame (..., 2) points."""
        xy = np.asarray(xy_phantom, float)
        normal_z = self.sample_fields(xy.reshape(-1, 2))[3]
        return (1.0 / normal_z).reshape(xy.shape[:-1])

    @property
    def top_z_m(self) -> float:
        """World height of the highest surface point."""
        return float(self.position_m[2] + self.height.max())

    # -- queries ---------------------------------------------------------------------------------
    def inside(self, xy_phantom: np.ndarray) -> np.ndarray:
        return np.all(np.abs(xy_phantom) < self.size_m / 2, axis=-1)

    def sample_fields(self, xy_phantom: np.ndarray) -> np.ndarray:
        """Bilinear lookup at (N, 2) phantom-frame points of the fields the contact model needs.

        Returns a (6, N) array: surface height (m), unit normal (x, y, z), E/3 = stiffness·cover/3 (Pa)
        and cover (m). Off the footprint the height is −1 m (nothing to touch there).
        """
        return bilinear(self.padded_fields, self.padded_origin_m, self.resolution_m, xy_phantom)

    def surface_height_world(self, xy_world: np.ndarray) -> np.ndarray:
        """World z of the surface under world (x, y) points; NaN outside the footprint."""
        xy_world = np.atleast_2d(np.asarray(xy_world, float))
        xyz = np.c_[xy_world, np.full(len(xy_world), self.position_m[2])]
        local = self.to_phantom(xyz)[:, :2]
        height = self.sample_fields(local)[0] + self.position_m[2]
        return np.where(self.inside(local), height, np.nan)

    def surface_normal_world(self, xy_world: np.ndarray) -> np.ndarray:
        xy_world = np.atleast_2d(np.asarray(xy_world, float))
        local = self.to_phantom(np.c_[xy_world, np.zeros(len(xy_world))])[:, :2]
        normal = self.sample_fields(local)[1:4].T
        return normal / np.linalg.norm(normal, axis=1, keepdims=True) @ self.rotation.T

    def site_world(self, site: Site) -> np.ndarray:
        """World position of the surface point over a site."""
        local = np.array([[site.xy_m[0], site.xy_m[1], 0.0]])
        local[0, 2] = self.sample_fields(local[:, :2])[0, 0]
        return self.to_world(local)[0]

    # -- point cloud and rendering -----------------------------------------------------------------
    def surface_cloud(self) -> tuple[np.ndarray, np.ndarray]:
        """The top surface as an open3d-processed cloud: (N, 3) points and unit normals, world frame.

        Regular samples at ``cloud_spacing_m``; normals estimated by open3d from 30 neighbours and
        oriented out of the phantom, as a depth camera's cloud would be processed.
        """
        import open3d as o3d

        half = self.size_m / 2 - 1e-6
        xs = np.arange(-half[0], half[0], self.cloud_spacing_m)
        ys = np.arange(-half[1], half[1], self.cloud_spacing_m)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        local = np.c_[gx.ravel(), gy.ravel(), self._surface_height(gx, gy).ravel()]
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(self.to_world(local)))
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=4 * self.cloud_spacing_m, max_nn=30))
        cloud.orient_normals_to_align_with_direction(np.array([0.0, 0.0, 1.0]))
        return np.asarray(cloud.points).copy(), np.asarray(cloud.normals).copy()

    def visual_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """A closed triangle mesh of the phantom (vertices in the phantom frame, triangle indices)."""
        n = [min(MAX_VISUAL_VERTICES_PER_AXIS, len(g)) for g in (self.grid_x, self.grid_y)]
        half = self.size_m / 2
        xs, ys = np.linspace(-half[0], half[0], n[0]), np.linspace(-half[1], half[1], n[1])
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        top = np.c_[gx.ravel(), gy.ravel(), self._surface_height(gx, gy).ravel()]
        bottom = top.copy()
        bottom[:, 2] = 0.0
        vertices = np.vstack([top, bottom])
        index = np.arange(n[0] * n[1]).reshape(n)
        faces = []
        a, b, c, d = index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]
        faces += [np.c_[a.ravel(), b.ravel(), c.ravel()], np.c_[a.ravel(), c.ravel(), d.ravel()]]
        # Side skirts from the rim of the top surface down to the base, and the base itself.
        rim = np.concatenate([index[:, 0], index[-1, 1:], index[-2::-1, -1], index[0, -2:0:-1]])
        nxt = np.roll(rim, -1)
        off = n[0] * n[1]
        faces += [np.c_[rim, rim + off, nxt + off], np.c_[rim, nxt + off, nxt]]
        faces += [np.array([[off + index[0, 0], off + index[-1, -1], off + index[-1, 0]],
                            [off + index[0, 0], off + index[0, -1], off + index[-1, -1]]])]
        triangles = np.vstack(faces)
        # Both windings, so the mesh shows from any side whatever the renderer culls.
        return vertices, np.vstack([triangles, triangles[:, ::-1]])

    def add_to_pybullet(self, client: int) -> int:
        """Add the phantom (and its inclusions) as a static visual body; returns the body id.

        The body has no collision shape: contact is the elastic model of ``contact.py``, applied to
        the arm as a wrench, not PyBullet's rigid contact.
        """
        import pybullet as p

        vertices, triangles = self.visual_mesh()
        visual = p.createVisualShape(p.GEOM_MESH, vertices=vertices.tolist(), indices=triangles.ravel().tolist(),
                                     rgbaColor=PHANTOM_COLOUR_RGBA, physicsClientId=client)
        orientation = p.getQuaternionFromEuler([0.0, 0.0, self.yaw_rad])
        body = p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=visual, basePosition=self.position_m.tolist(),
                                 baseOrientation=orientation, physicsClientId=client)
        for inc in self.inclusions:
            sphere = p.createVisualShape(p.GEOM_SPHERE, radius=inc.diameter_m / 2, rgbaColor=INCLUSION_COLOUR_RGBA,
                                         physicsClientId=client)
            p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=sphere,
                              basePosition=self.to_world(inc.center_m).tolist(), physicsClientId=client)
        return body
