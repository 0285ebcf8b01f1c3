"""A Xela uSkin-like tactile skin: rows × cols taxels, each a normal and two shear forces (N).

Each taxel integrates the contact forces of the pad samples through a bell-shaped (Gaussian)
receptive field that overlaps its neighbours'. The weights of one sample sum to one over the taxels,
so the taxels together report the whole pad force, as a calibrated skin does. Each taxel also has its
own fixed gain error and white noise per reading, drawn from the skin's seed.

Readings are in the pad frame: ``normal`` is the compression along the pad's z axis (positive when
pressed), ``shear_x`` and ``shear_y`` are the tangential force the surface exerts on the taxel. A pad
sliding along +y is dragged back by friction, so its shear_y is negative while it slides.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from palpation_ros.config import check_positive, from_params, param
from palpation_ros.phantoms.contact import ContactPatch, Pad


@dataclasses.dataclass(frozen=True)
class TactileConfig:
    rate_hz: float = param(100.0, "skin sampling rate (Hz)")
    receptive_field_sigma_m: float = param(0.0035, "taxel receptive field width (m)")
    normal_noise_n: float = param(0.004, "white noise on normal forces (N)")
    shear_noise_n: float = param(0.002, "white noise on shear (N)")
    gain_spread: float = param(0.03, "standard deviation of the per-taxel gain error")

    def __post_init__(self):
        check_positive("TactileConfig", rate_hz=self.rate_hz, receptive_field_sigma_m=self.receptive_field_sigma_m)
        if min(self.normal_noise_n, self.shear_noise_n, self.gain_spread) < 0:
            raise ValueError("TactileConfig: noise and gain spread must be >= 0")

    @classmethod
    def from_params(cls, params: dict) -> "TactileConfig":
        return from_params(cls, params, "tactile_sensor parameters")


class TactileSkin:
    """Turns a ContactPatch into a (rows, cols, 3) array of taxel readings (normal, shear x, shear y)."""

    def __init__(self, pad: Pad, config: TactileConfig = TactileConfig(), seed: int = 0):
        self.pad = pad
        self.config = config
        self.shape = (pad.config.rows, pad.config.cols, 3)
        d2 = np.sum((pad.taxel_xy[:, None, :] - pad.sample_xy[None, :, :]) ** 2, axis=2)
        field = np.exp(-d2 / (2 * config.receptive_field_sigma_m ** 2))
        self.weights = field / field.sum(axis=0, keepdims=True)    # (taxels, samples)
        self.rng = np.random.default_rng(seed)
        self.gain = 1.0 + config.gain_spread * self.rng.standard_normal(len(pad.taxel_xy))

    def read(self, patch: ContactPatch) -> np.ndarray:
        force_pad = patch.sample_force_n @ patch.rotation            # (samples, 3) in pad axes
        taxel = (self.weights @ force_pad) * self.gain[:, None]
        noise = self.rng.standard_normal(taxel.shape) * np.array(
            [self.config.shear_noise_n, self.config.shear_noise_n, self.config.normal_noise_n])
        taxel = taxel + noise
        readings = np.stack([-taxel[:, 2], taxel[:, 0], taxel[:, 1]], axis=1)
        return readings.reshape(self.shape)

    @staticmethod
    def total_force(readings: np.ndarray) -> np.ndarray:
        """The pad force in pad axes (x, y, z) from the summed taxels, for /tactile/wrench."""
        normal, shear_x, shear_y = readings.reshape(-1, 3).sum(axis=0)
        return np.array([shear_x, shear_y, -normal])
