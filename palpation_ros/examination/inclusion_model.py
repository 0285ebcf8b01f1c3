"""How an inclusion of diameter d under c of silicone shows on the stiffness map, and the fit that inverts it.

The forward model is the simulator's own: a phantom with that inclusion (``phantoms/phantom.py``:
the shortened soft column over the sphere, spread by the half-space blur) answers a pad pressed by δ
with the neo-Hookean pressure of ``phantoms/contact.py``, and each taxel integrates those pressures
through its receptive field (``sensors/tactile.py``). What the map holds for a taxel centred at
offset u from the inclusion is that taxel's pressure over the pressure the inclusion-free silicone
gives at the same δ (the map's apparent modulus over its background), so the predicted profile is

    R(u) = Σ_k w_k · p(u + o_k) / p_background,

with (o_k, w_k) the offsets from a taxel centre to the pad's samples and their receptive weights,
normalised per taxel and averaged over the pad's taxels (the map mixes them all). The phantom is a
block of the examined phantom's layers, as thick as its silicone over the inclusion's centre: the
blur and the column both depend on that thickness (a 5 mm cover over a 20 mm block quadruples the
column's stiffness; over 40 mm it multiplies it by eight), and over the few centimetres of a
profile a dome's slope changes it little. Profiles are computed on a lattice of d and c
(``LATTICE_M``) and interpolated between them, so a fit costs a few profiles once per phantom.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage, optimize

from palpation_ros.phantoms.contact import Pad, neo_hookean_pressure
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin

LATTICE_M = 0.0005          # step of the (diameter, cover, thickness) lattice of precomputed profiles
INDENTATION_STEP_M = 0.0005  # profiles are computed at the indentation rounded to this (±2 % of a peak)
KERNEL_CUTOFF = 1e-3        # receptive weights below this share of the largest are dropped
COARSE_STEP_MM = 3.0        # the coarse search's lattice over diameter and cover (each point one profile to compute)
_pressure = np.vectorize(neo_hookean_pressure, otypes=[float])


@dataclasses.dataclass(frozen=True)
class InclusionFit:
    xy_m: np.ndarray          # centre, phantom frame
    diameter_m: float
    cover_m: float            # silicone over the inclusion's top
    diameter_std_m: float     # from the fit's Jacobian and the map's per-cell noise
    cover_std_m: float
    rms: float                # root mean square of the residuals over their noise (≈ 1 when the model fits)
    explained: float          # share of the cells' chi-square about the background (no inclusion) the sphere explains

    @property
    def depth_m(self) -> float:
        """From the surface to the inclusion's centre, as ``depth_m`` in a phantom definition."""
        return self.cover_m + self.diameter_m / 2


def receptive_kernel(pad: Pad, tactile: TactileConfig) -> tuple[np.ndarray, np.ndarray]:
    """(offsets (K, 2) m from a taxel centre to pad samples, weights (K,) summing to 1): the mean taxel's
    receptive field, each taxel's weights normalised as its flat-field gain normalises its reading."""
    weights = TactileSkin(pad, tactile).weights                        # (taxels, samples)
    weights = weights / weights.sum(axis=1, keepdims=True) / len(weights)
    offsets = pad.sample_xy[None, :, :] - pad.taxel_xy[:, None, :]      # (taxels, samples, 2)
    pitch = pad.config.taxel_pitch_m / pad.config.samples_per_taxel     # offsets lie on the sample lattice
    keys = np.round(offsets.reshape(-1, 2) / pitch).astype(int)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    summed = np.bincount(inverse.ravel(), weights.ravel(), len(unique))
    keep = summed > KERNEL_CUTOFF * summed.max()
    return unique[keep] * pitch, summed[keep] / summed[keep].sum()


class InclusionProfiles:
    """Predicted map profiles log R(u) of inclusions in blocks of ``phantom``'s silicone (module docstring)."""

    def __init__(self, phantom: Phantom, pad: Pad, tactile: TactileConfig, window_m: float):
        self.phantom = phantom
        self.window_m = window_m
        offsets, self.weights = receptive_kernel(pad, tactile)
        self.pitch_m = pad.config.taxel_pitch_m / pad.config.samples_per_taxel
        self.kernel_index = np.round(offsets / self.pitch_m).astype(int)
        reach = np.abs(self.kernel_index).max(axis=0)
        self.half_u = int(np.ceil(window_m / self.pitch_m)) + 1             # profile lattice: ±half_u pitches
        self.half_p = self.half_u + reach                                      # pressure lattice it needs
        self._cache: dict[tuple, np.ndarray] = {}

    def _block(self, thickness_m: float, diameter_m: float, cover_m: float) -> Phantom:
        half = (self.half_p.max() + 2) * self.pitch_m + 0.005
        layers = [{"thickness_m": layer.thickness_m, "youngs_modulus_pa": layer.youngs_modulus_pa}
                  for layer in self.phantom.layers]
        return Phantom("profile", {
            "pose": {"position_m": [0.0, 0.0, 0.0]},
            "shape": {"kind": "block", "size_m": [2 * half, 2 * half], "thickness_m": thickness_m},
            "layers": layers, "grid_resolution_m": self.phantom.resolution_m,
            "inclusions": [{"label": "fit", "center_xy_m": [0.0, 0.0], "depth_m": cover_m + diameter_m / 2,
                            "diameter_m": diameter_m}]})

    def _lattice_profile(self, thickness_key: int, indentation_key: int, diameter_key: int, cover_key: int
                         ) -> np.ndarray:
        key = (thickness_key, indentation_key, diameter_key, cover_key)
        if key not in self._cache:
            thickness, indentation = thickness_key * LATTICE_M, indentation_key * INDENTATION_STEP_M
            block = self._block(thickness, diameter_key * LATTICE_M, cover_key * LATTICE_M)
            ix, iy = (np.arange(-h, h + 1) * self.pitch_m for h in self.half_p)
            gx, gy = np.meshgrid(ix, iy, indexing="ij")
            fields = block.sample_fields(np.c_[gx.ravel(), gy.ravel()])
            pressure = _pressure(indentation, fields[4], fields[5]).reshape(gx.shape)
            far = block.sample_fields(np.array([[block.size_m[0] / 2 - 1e-3, 0.0]]))
            background = float(_pressure(indentation, far[4], far[5])[0])
            kernel = np.zeros(tuple(2 * self.kernel_index.max(axis=0) + 1))
            centre = self.kernel_index.max(axis=0)
            np.add.at(kernel, tuple((self.kernel_index + centre).T), self.weights)
            # correlate: out(u) = Σ_k w_k p(u + o_k) over the kernel centred on u.
            shifted = ndimage.correlate(pressure, kernel, mode="nearest")
            rim = self.half_p - self.half_u
            profile = shifted[rim[0]:shifted.shape[0] - rim[0], rim[1]:shifted.shape[1] - rim[1]]
            self._cache[key] = np.log(profile / background)
        return self._cache[key]

    def log_ratio(self, offsets_m: np.ndarray, diameter_m: float, cover_m: float, thickness_m: float,
                  indentation_m: float) -> np.ndarray:
        """Predicted log R at phantom-frame offsets (n, 2) from the centre, interpolated on the lattice;
        0 beyond the profile's window (the inclusion no longer shows there). The diameter and cover must
        leave gel under the sphere (``room_m``); a lattice point that would not is computed in a block
        just thick enough for it (half a lattice step thicker at most)."""
        thickness_key = int(np.floor(thickness_m / LATTICE_M))
        indentation_key = max(1, int(round(indentation_m / INDENTATION_STEP_M)))
        fd, fc = diameter_m / LATTICE_M, cover_m / LATTICE_M
        d0, c0 = int(np.floor(fd)), int(np.floor(fc))
        wd, wc = fd - d0, fc - c0
        coords = (np.asarray(offsets_m) / self.pitch_m + self.half_u).T
        total = np.zeros(len(offsets_m))
        for d_key, c_key, weight in ((d0, c0, (1 - wd) * (1 - wc)), (d0 + 1, c0, wd * (1 - wc)),
                                     (d0, c0 + 1, (1 - wd) * wc), (d0 + 1, c0 + 1, wd * wc)):
            if weight == 0.0:
                continue
            block_key = max(thickness_key, d_key + c_key + 1)
            profile = self._lattice_profile(block_key, indentation_key, d_key, c_key)
            total += weight * ndimage.map_coordinates(profile, coords, order=1, mode="constant", cval=0.0)
        return total


def room_m(thickness_m: float) -> float:
    """The largest diameter + cover the profiles hold in silicone this thick (gel left under the sphere)."""
    return (np.floor(thickness_m / LATTICE_M) - 1) * LATTICE_M


def fit_inclusion(profiles: InclusionProfiles, xy_m: np.ndarray, log_ratio: np.ndarray, variance: np.ndarray,
                  start_xy_m: np.ndarray, thickness_m: float, indentation_m: float,
                  diameter_range_m: tuple[float, float], max_cover_m: float) -> InclusionFit | None:
    """Least squares over (centre, diameter, cover) of the predicted profile to the map's cells around
    ``start_xy_m``: their positions (n, 2), observed log ratios and noise variances. A coarse search over
    the lattice picks the start (the problem has local minima between a small shallow and a large deep
    inclusion); None when the cells cannot constrain the four parameters."""
    if len(xy_m) < 8:
        return None
    scale = 1.0 / np.sqrt(variance)
    room = room_m(thickness_m)
    low_d, high_d = diameter_range_m[0], min(diameter_range_m[1], room - LATTICE_M)
    if high_d <= low_d:
        return None

    def split(p):  # p in mm: x, y, diameter, cover; the cover kept inside the silicone
        diameter = p[2] * 1e-3
        return diameter, min(p[3] * 1e-3, room - diameter)

    def residuals(p):
        diameter, cover = split(p)
        predicted = profiles.log_ratio(xy_m - p[:2] * 1e-3, diameter, cover, thickness_m, indentation_m)
        return (log_ratio - predicted) * scale

    start = np.asarray(start_xy_m, float) * 1e3
    top_cover = min(max_cover_m, room - low_d)
    candidates = [np.r_[start, diameter, cover]
                  for diameter in np.arange(np.ceil(low_d * 1e3), high_d * 1e3 + 1e-9, COARSE_STEP_MM)
                  for cover in np.arange(1.0, min(top_cover, room - diameter * 1e-3) * 1e3 + 1e-9, COARSE_STEP_MM)]
    if not candidates:
        return None
    first = min(candidates, key=lambda p: float(np.sum(residuals(p) ** 2)))
    lower = np.r_[start - profiles.window_m * 1e3 / 2, low_d * 1e3, 1.0]
    upper = np.r_[start + profiles.window_m * 1e3 / 2, high_d * 1e3, top_cover * 1e3]
    result = optimize.least_squares(residuals, np.clip(first, lower + 1e-6, upper - 1e-6), bounds=(lower, upper),
                                    diff_step=1e-3, loss="soft_l1", f_scale=3.0, max_nfev=200)
    try:
        std = np.sqrt(np.clip(np.diag(np.linalg.inv(result.jac.T @ result.jac)), 0.0, None)) * 1e-3
    except np.linalg.LinAlgError:
        std = np.full(4, np.inf)
    diameter, cover = split(result.x)
    chi_square = float(np.sum(residuals(result.x) ** 2))
    background_chi_square = float(np.sum((log_ratio * scale) ** 2))
    explained = 1.0 - chi_square / background_chi_square if background_chi_square > 0 else 0.0
    return InclusionFit(result.x[:2] * 1e-3, float(diameter), float(cover), float(std[2]), float(std[3]),
                        float(np.sqrt(chi_square / len(xy_m))), explained)
