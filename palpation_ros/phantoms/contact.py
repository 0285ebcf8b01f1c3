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

import numpy as np

from palpation_ros.config import check_positive, from_params
from palpation_ros.phantoms.phantom import Phantom

SLIP_VELOCITY_M_S = 0.005
MAX_STRAIN = 0.9  # the column never collapses completely: a rigid inclusion or base stops it


@dataclasses.dataclass(frozen=True)
class PadConfig:
    """The tactile pad on the left fingertip: a rows × cols taxel grid (rows along pad x)."""

    rows: int = 4
    cols: int = 6
    taxel_pitch_m: float = 0.0047
    samples_per_taxel: int = 3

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


@dataclasses.dataclass(frozen=True)
class ContactPatch:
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


def skew(w: np.ndarray) -> np.ndarray:
    """The matrix [w]× with [w]× v = w × v (np.cross is slow on the 1 kHz path)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def no_contact(pad: Pad, rotation: np.ndarray) -> ContactPatch:
    n = len(pad.sample_xy)
    zero = np.zeros(3)
    return ContactPatch(np.zeros(n), np.zeros((n, 3)), zero, zero.copy(), 0.0, rotation)


def neo_hookean_pressure(indentation_m: np.ndarray, third_modulus_pa: np.ndarray,
                         cover_m: np.ndarray) -> np.ndarray:
    """Pressure (Pa) of soft columns of modulus E = 3·third_modulus_pa and thickness T indented by d ≥ 0."""
    stretch = 1.0 - np.clip(indentation_m / cover_m, 0.0, MAX_STRAIN)
    return third_modulus_pa * (1.0 / stretch ** 2 - stretch)


def contact_patch(phantom: Phantom, pad: Pad, position: np.ndarray, rotation: np.ndarray,
                  velocity: np.ndarray, angular_velocity: np.ndarray) -> ContactPatch:
    """Contact of the pad at pose (position m, rotation) moving with twist (m/s, rad/s), world frame."""
    # Cheap exit: the lowest pad corner above the phantom's highest point touches nothing.
    half = pad.size_m / 2
    lowest = position[2] - abs(rotation[2, 0]) * half[0] - abs(rotation[2, 1]) * half[1]
    if lowest > phantom.top_z_m:
        return no_contact(pad, rotation)
    offsets = pad.sample_points @ rotation.T                       # (S, 3) sample positions about the pad
    local = phantom.to_phantom(position + offsets)
    height, nx, ny, nz, third_modulus, cover = phantom.sample_fields(local[:, :2])
    depth = (height - local[:, 2]) * nz
    if not (depth > 0.0).any():
        return no_contact(pad, rotation)
    depth = np.maximum(depth, 0.0)
    pressure = neo_hookean_pressure(depth, third_modulus, cover)
    normal = np.stack([nx, ny, nz], axis=1) @ phantom.rotation.T
    slip = velocity + offsets @ skew(angular_velocity).T             # v + ω × r per sample
    slip -= np.sum(slip * normal, axis=1, keepdims=True) * normal
    speed = np.sqrt(np.sum(slip ** 2, axis=1, keepdims=True) + SLIP_VELOCITY_M_S ** 2)
    traction = -phantom.friction_coefficient * pressure[:, None] * slip / speed
    sample_force = pad.sample_area_m2 * (pressure[:, None] * normal + traction)
    moments = offsets.T @ sample_force                               # Σ r_i f_j; its skew part is Σ r × f
    torque = np.array([moments[1, 2] - moments[2, 1], moments[2, 0] - moments[0, 2],
                       moments[0, 1] - moments[1, 0]])
    return ContactPatch(pressure, sample_force, sample_force.sum(axis=0), torque, float(depth.max()), rotation)
