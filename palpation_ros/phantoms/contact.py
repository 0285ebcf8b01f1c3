"""Soft contact between the tactile pad and a phantom: pressure over the pad, and the wrench it makes.

The pad is sampled by a grid of points. Each point that is below the phantom surface indents the soft
column under it by d (along the surface normal), and the column answers with the uniaxial
neo-Hookean pressure

    p = (E / 3) · (1/λ² − λ),  λ = 1 − d / T,  E = k · T,

where k (Pa/m) and T (m) are the phantom's stiffness and cover at that point; for small d this is
p ≈ k · d, and it stiffens as the column is squeezed towards an inclusion or the base. Sliding adds a
Coulomb friction traction μ·p against the local slip velocity, smoothed below ``SLIP_VELOCITY_M_S``
so that a resting pad feels viscous rather than chattering friction.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numba
import numpy as np

from palpation_ros.config import check_positive, from_params, param
from palpation_ros.phantoms.phantom import Phantom

SLIP_VELOCITY_M_S = 0.005
MAX_STRAIN = 0.9  # the column never collapses completely: a rigid inclusion or base stops it


@dataclasses.dataclass(frozen=True)
class PadConfig:
    """The tactile pad on the left fingertip: a rows × cols taxel grid (rows along pad x)."""

    rows: int = param(4, "taxel rows (along the pad's x)")
    cols: int = param(6, "taxel columns (along the pad's y)")
    taxel_pitch_m: float = param(0.0047, "taxel spacing (m)")
    samples_per_taxel: int = param(3, "contact samples per taxel pitch")

    def __post_init__(self):
        check_positive("PadConfig", rows=self.rows, cols=self.cols, taxel_pitch_m=self.taxel_pitch_m,
                       samples_per_taxel=self.samples_per_taxel)

    @classmethod
    def from_params(cls, params: dict) -> "PadConfig":
        return from_params(cls, params, "pad parameters")


class Pad:
    """Sample points and taxel centres of the pad, in the pad frame (metres, z = 0 is the pad face)."""

    def __init__(self, config: PadConfig = PadConfig()):
        self.config = config
        self.size_m = np.array([config.rows, config.cols]) * config.taxel_pitch_m
        self.taxel_xy = self._grid(config.rows, config.cols, config.taxel_pitch_m)
        n = config.samples_per_taxel
        self.sample_xy = self._grid(config.rows * n, config.cols * n, config.taxel_pitch_m / n)
        self.sample_area_m2 = (config.taxel_pitch_m / n) ** 2
        self.sample_points = np.c_[self.sample_xy, np.zeros(len(self.sample_xy))]

    @staticmethod
    def _grid(rows: int, cols: int, pitch: float) -> np.ndarray:
        xs = (np.arange(rows) - (rows - 1) / 2) * pitch
        ys = (np.arange(cols) - (cols - 1) / 2) * pitch
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        return np.c_[gx.ravel(), gy.ravel()]


class ContactPatch(NamedTuple):
    """The pad's contact with the phantom at one instant (world frame unless named otherwise)."""

    pressure_pa: np.ndarray        # (S,) per pad sample
    sample_force_n: np.ndarray     # (S, 3) force the phantom exerts on each sample (pressure + friction)
    force_n: np.ndarray            # (3,) total force on the pad
    torque_nm: np.ndarray          # (3,) total torque about the pad origin
    indentation_m: float           # deepest indentation under the pad
    rotation: np.ndarray           # pad axes in world, to express readings in the pad frame

    @property
    def in_contact(self) -> bool:
        return self.indentation_m > 0.0

    @property
    def wrench(self) -> np.ndarray:
        return np.concatenate([self.force_n, self.torque_nm])


def no_contact(pad: Pad, rotation: np.ndarray) -> ContactPatch:
    n = len(pad.sample_xy)
    zero = np.zeros(3)
    return ContactPatch(np.zeros(n), np.zeros((n, 3)), zero, zero.copy(), 0.0, rotation)


def neo_hookean_pressure(indentation_m: float, third_modulus_pa: float, cover_m: float) -> float:
    """Pressure (Pa) of a soft column of modulus E = 3·third_modulus_pa and thickness T indented by d ≥ 0."""
    stretch = 1.0 - min(max(indentation_m / cover_m, 0.0), MAX_STRAIN)
    return third_modulus_pa * (1.0 / stretch ** 2 - stretch)


_pressure = numba.njit(cache=True)(neo_hookean_pressure)


@numba.njit(cache=True, inline="always")
def _corner_mix(fields, f, ix, iy, wx, wy):
    """Bilinear interpolation of field f between grid cells (ix, iy) and (ix + 1, iy + 1)."""
    return ((1 - wx) * (1 - wy) * fields[f, ix, iy] + wx * (1 - wy) * fields[f, ix + 1, iy]
            + (1 - wx) * wy * fields[f, ix, iy + 1] + wx * wy * fields[f, ix + 1, iy + 1])


_VECTOR, _MATRIX, _GRID = numba.float64[:], numba.float64[:, :], numba.float64[:, :, :]  # any memory layout


# Compiled when this module is imported (its argument types given), not at its first call: that call is
# a follower's first touch of the phantom, and compiling there (0.44 s from numba's cache, seconds in a
# fresh clone) stalled its 500 Hz loop as long (2026-12-24: 283-2418 ms without a state).
@numba.njit((_GRID, _VECTOR, numba.float64, _MATRIX, _MATRIX, _VECTOR, _VECTOR, _MATRIX, _VECTOR, _VECTOR,
             numba.float64, numba.float64, _VECTOR, _MATRIX), cache=True)
def _patch_kernel(fields, origin, inverse_resolution, samples, rotation, position, phantom_position,
                  phantom_rotation, velocity, angular_velocity, friction, area, pressure, sample_force):
    """Fills ``pressure`` (S,) and ``sample_force`` (S, 3); returns (force, torque, deepest indentation).

    Compiled and written in scalars, because at 1 kHz the same arithmetic as numpy array calls
    costs ~100 µs in call overheads. R = pad rotation, Q = phantom rotation, both row-major.
    """
    _, nx, ny = fields.shape
    force = np.zeros(3)
    torque = np.zeros(3)
    deepest = 0.0
    R, Q, v, w = rotation, phantom_rotation, velocity, angular_velocity
    for i in range(samples.shape[0]):
        sx, sy = samples[i, 0], samples[i, 1]  # pad-frame sample (z = 0 on the pad face)
        ox = R[0, 0] * sx + R[0, 1] * sy        # its offset from the pad origin, world
        oy = R[1, 0] * sx + R[1, 1] * sy
        oz = R[2, 0] * sx + R[2, 1] * sy
        dx = position[0] + ox - phantom_position[0]
        dy = position[1] + oy - phantom_position[1]
        dz = position[2] + oz - phantom_position[2]
        lx = Q[0, 0] * dx + Q[1, 0] * dy + Q[2, 0] * dz  # phantom frame: Qᵀ (p − t)
        ly = Q[0, 1] * dx + Q[1, 1] * dy + Q[2, 1] * dz
        lz = Q[0, 2] * dx + Q[1, 2] * dy + Q[2, 2] * dz
        fx = min(max((lx - origin[0]) * inverse_resolution, 0.0), nx - 1.000001)
        fy = min(max((ly - origin[1]) * inverse_resolution, 0.0), ny - 1.000001)
        ix, iy = int(fx), int(fy)
        wx, wy = fx - ix, fy - iy
        # Bilinear lookup of (height, normal xyz, E/3, cover) in the padded phantom grid.
        h = _corner_mix(fields, 0, ix, iy, wx, wy)
        nzl = _corner_mix(fields, 3, ix, iy, wx, wy)
        depth = (h - lz) * nzl
        if depth <= 0.0:
            pressure[i] = 0.0
            sample_force[i, 0] = sample_force[i, 1] = sample_force[i, 2] = 0.0
            continue
        deepest = max(deepest, depth)
        nxl = _corner_mix(fields, 1, ix, iy, wx, wy)
        nyl = _corner_mix(fields, 2, ix, iy, wx, wy)
        e3 = _corner_mix(fields, 4, ix, iy, wx, wy)
        cover = _corner_mix(fields, 5, ix, iy, wx, wy)
        p = _pressure(depth, e3, cover)
        nx_ = Q[0, 0] * nxl + Q[0, 1] * nyl + Q[0, 2] * nzl  # normal in world: Q n
        ny_ = Q[1, 0] * nxl + Q[1, 1] * nyl + Q[1, 2] * nzl
        nz_ = Q[2, 0] * nxl + Q[2, 1] * nyl + Q[2, 2] * nzl
        # Slip: the sample's velocity v + ω × r, without its normal part.
        ux = v[0] + w[1] * oz - w[2] * oy
        uy = v[1] + w[2] * ox - w[0] * oz
        uz = v[2] + w[0] * oy - w[1] * ox
        un = ux * nx_ + uy * ny_ + uz * nz_
        ux, uy, uz = ux - un * nx_, uy - un * ny_, uz - un * nz_
        drag = friction * p / np.sqrt(ux * ux + uy * uy + uz * uz + SLIP_VELOCITY_M_S ** 2)
        f0 = area * (p * nx_ - drag * ux)
        f1 = area * (p * ny_ - drag * uy)
        f2 = area * (p * nz_ - drag * uz)
        pressure[i] = p
        sample_force[i, 0], sample_force[i, 1], sample_force[i, 2] = f0, f1, f2
        force[0] += f0
        force[1] += f1
        force[2] += f2
        torque[0] += oy * f2 - oz * f1
        torque[1] += oz * f0 - ox * f2
        torque[2] += ox * f1 - oy * f0
    return force, torque, deepest


def contact_patch(phantom: Phantom, pad: Pad, position: np.ndarray, rotation: np.ndarray,
                  velocity: np.ndarray, angular_velocity: np.ndarray) -> ContactPatch:
    """Contact of the pad at pose (position m, rotation) moving with twist (m/s, rad/s), world frame."""
    # Cheap exit: the lowest pad corner above the phantom's highest point touches nothing.
    half = pad.size_m / 2
    lowest = position[2] - abs(rotation[2, 0]) * half[0] - abs(rotation[2, 1]) * half[1]
    if lowest > phantom.top_z_m:
        return no_contact(pad, rotation)
    pressure = np.empty(len(pad.sample_points))
    sample_force = np.empty((len(pad.sample_points), 3))
    force, torque, deepest = _patch_kernel(
        phantom.padded_fields, phantom.padded_origin_m, 1.0 / phantom.resolution_m, pad.sample_points,
        np.ascontiguousarray(rotation, dtype=float), np.asarray(position, dtype=float), phantom.position_m,
        phantom.rotation, np.asarray(velocity, dtype=float), np.asarray(angular_velocity, dtype=float),
        phantom.friction_coefficient, pad.sample_area_m2, pressure, sample_force)
    if deepest == 0.0:
        return no_contact(pad, rotation)
    return ContactPatch(pressure, sample_force, force, torque, deepest, rotation)
