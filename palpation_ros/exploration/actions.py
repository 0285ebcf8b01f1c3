"""Point-palpation actions of seed 002 and the explorer's parameters (``config/exploration.yaml``).

An action is six constant parameters (A_rx, A_ry, A_z, ω_rx, ω_ry, ω_z). Relative to the start pose
over a site (pad pressed ``press_depth_m`` into the surface, pointing down), for t ∈ [0, duration]:

    rx(t) = A_rx · s(ω_rx, t)    rotation about the pad's x axis (rad)
    ry(t) = A_ry · s(ω_ry, t)    rotation about the pad's y axis (rad)
    z(t)  = A_z  · s(ω_z,  t)    extra depth into the phantom (m, positive = deeper)

with s(ω, t) = sin(ω t). **ω is an angular frequency in rad/s.** The seed gives no unit; rad/s is
chosen because its ranges (ω_z ∈ [0.5, 2], ω_rx,ry ∈ [1, 3]) then give 0.24–1.4 cycles in 3 s, a
palpation that the 35 tactile samples over 3 s (11.7 Hz) resolve, whereas in Hz ω = 3 would be 9
cycles of ±10° in 3 s, sampled at under 4 samples per cycle, and a far more violent motion than the
seed's supplementary movie suggests.

**On/off actions (2^6 = 64).** Action id m has parameter i on when bit i of m is set (order A_rx,
A_ry, A_z, ω_rx, ω_ry, ω_z); an off parameter is 0. An axis with A on and ω off holds the static
offset A (s = 1: a fixed tilt or extra depth, reached during the approach), so that ω = 0 is not
equivalent to A = 0; an axis with A off does not move whatever ω. Each on parameter is drawn once,
uniformly in its range of the seed's Table 2, from ``action_seed`` (action 63 has all six on).
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np

from palpation_ros.config import check_positive, from_params, node_params, read_params_file, config_dir, param
from palpation_ros.exploration.small_data import PROTOCOLS, SmallDataConfig

PARAM_NAMES = ("A_rx", "A_ry", "A_z", "omega_rx", "omega_ry", "omega_z")
N_ACTIONS = 64
PARAMS_FILE = "exploration.yaml"
NODE = "explorer"


@dataclasses.dataclass(frozen=True)
class ExplorerConfig:
    duration_s: float = param(3.0, "one action's length (s)")
    time_samples: int = param(35, "tactile images per action")
    channel: str = param("normal", "normal | shear_x | shear_y | all")
    a_rx_range_rad: tuple = param((-np.pi / 18, np.pi / 18), "range of the roll amplitude A_rx an 'on' action draws "
                                                             "(rad)")
    a_ry_range_rad: tuple = param((-np.pi / 18, np.pi / 18), "range of the pitch amplitude A_ry an 'on' action draws "
                                                             "(rad)")
    a_z_range_m: tuple = param((0.002, 0.01), "range of the press amplitude A_z an 'on' action draws (m)")
    omega_rx_range_rad_s: tuple = param((1.0, 3.0), "range of the roll angular frequency an 'on' action draws (rad/s)")
    omega_ry_range_rad_s: tuple = param((1.0, 3.0), "range of the pitch angular frequency an 'on' action draws (rad/s)")
    omega_z_range_rad_s: tuple = param((0.5, 2.0), "range of the press angular frequency an 'on' action draws (rad/s)")
    action_seed: int = param(0, "draws the 64 on/off actions")
    press_depth_m: float = param(0.002, "start pose depth below the surface (m)")
    approach_height_m: float = param(0.005, "descent start above the surface (m)")
    approach_s: float = param(0.4, "duration of the descent to the start pose (s)")
    settle_s: float = param(0.1, "hold at the start pose before the action (s)")
    retreat_s: float = param(0.2, "duration of the lift after the action (s)")
    retreat_height_m: float = param(0.01, "the lift ends this far above the surface (m)")
    site_jitter_m: float = param(0.001, "placement repeatability, SD in x and y (m)")
    depth_jitter_m: float = param(0.0002, "start depth SD (m)")
    path_period_s: float = param(0.01, "pose spacing of the published paths (s)")
    timestep_s: float = param(0.002, "physics tick of the in-process rig, palpation explore (s)")
    samples: int = param(20, "palpations per (class, action)")
    train_fraction: float = param(0.6, "training share per (class, action)")
    seed: int = param(0, "placement jitter and split seed")
    protocol: str = param("auto", "auto | split | small (exploration/small_data.py); auto: small when an action has "
                                  "fewer than small_below training palpations of a class")
    small_below: int = param(5, "auto protocol: below this many training palpations of a class, the small-data "
                                "protocol")
    prior_strength: float = param(4.0, "variance prior: a class's variance towards its action's pooled one, in "
                                       "pseudo-palpations")
    shared_prior_strength: float = param(16.0, "variance prior: an action's pooled variance towards the actions' "
                                               "mean, in degrees of freedom")
    cv_folds: int = param(5, "stratified cross-validation folds (leave-one-out when a class has fewer palpations)")
    cv_repeats: int = param(10, "repeats of the cross-validation")
    workers: int = param(0, "processes palpating in parallel (in-process rig); 0 = min(2, CPU count)")

    def __post_init__(self):
        check_positive("ExplorerConfig", duration_s=self.duration_s, time_samples=self.time_samples,
                       timestep_s=self.timestep_s, path_period_s=self.path_period_s, samples=self.samples,
                       approach_s=self.approach_s, retreat_s=self.retreat_s)
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"ExplorerConfig: protocol must be one of {', '.join(PROTOCOLS)}, got {self.protocol!r}")
        if self.channel not in ("normal", "shear_x", "shear_y", "all"):
            raise ValueError(f"ExplorerConfig: channel must be normal, shear_x, shear_y or all, got {self.channel!r}")
        if self.workers < 0:
            raise ValueError(f"ExplorerConfig: workers must be >= 1, or 0 for min(2, CPU count), got {self.workers}")
        if self.workers == 0:
            object.__setattr__(self, "workers", min(2, os.cpu_count() or 1))
        self.small_data  # checks the small-data settings
        if not 0.0 < self.train_fraction < 1.0:
            raise ValueError(f"ExplorerConfig: train_fraction must be in (0, 1), got {self.train_fraction}")
        for name in ("a_rx_range_rad", "a_ry_range_rad", "a_z_range_m", "omega_rx_range_rad_s",
                     "omega_ry_range_rad_s", "omega_z_range_rad_s"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"ExplorerConfig: {name} must be [low, high], got {[lo, hi]}")

    @property
    def small_data(self) -> SmallDataConfig:
        return SmallDataConfig(self.small_below, self.prior_strength, self.cv_folds, self.cv_repeats,
                               self.shared_prior_strength)

    @property
    def ranges(self) -> np.ndarray:
        return np.array([self.a_rx_range_rad, self.a_ry_range_rad, self.a_z_range_m, self.omega_rx_range_rad_s,
                         self.omega_ry_range_rad_s, self.omega_z_range_rad_s], dtype=float)

    @classmethod
    def load(cls, params_file=None, **overrides) -> "ExplorerConfig":
        path = params_file or config_dir() / PARAMS_FILE
        params = node_params(read_params_file(path), NODE)
        params.update({k: v for k, v in overrides.items() if v is not None})
        return cls.from_params(params)

    @classmethod
    def from_params(cls, params: dict) -> "ExplorerConfig":
        return from_params(cls, params, f"{NODE} parameters")


def on_off_actions(config: ExplorerConfig = ExplorerConfig()) -> np.ndarray:
    """(64, 6) parameters of the 2^6 on/off actions; row m has parameter i on iff bit i of m is set."""
    rng = np.random.default_rng(config.action_seed)
    lo, hi = config.ranges.T
    values = rng.uniform(lo, hi, size=(N_ACTIONS, 6))
    mask = (np.arange(N_ACTIONS)[:, None] >> np.arange(6)[None, :]) & 1
    return values * mask


def parse_action_ids(text: str, n: int = N_ACTIONS) -> list[int]:
    """"all", or a comma list of ids and ranges like "0,7,63" or "0-15" (sorted, unique)."""
    text = text.strip()
    if text == "all":
        return list(range(n))
    ids: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                lo, hi = (int(v) for v in part.split("-"))
                ids.extend(range(lo, hi + 1))
            elif part.strip():
                ids.append(int(part))
    except ValueError:
        raise ValueError(f"actions: expected 'all' or ids like '0,7,63' or '0-15', got {text!r}") from None
    bad = [i for i in ids if not 0 <= i < n]
    if bad or not ids:
        raise ValueError(f"actions: ids must be in 0..{n - 1}, got {text!r}")
    return sorted(set(ids))


def trajectory(params, t) -> np.ndarray:
    """(len(t), 3) offsets (rx rad, ry rad, z m) of an action at times t (s); see the module docstring."""
    params = np.asarray(params, float)
    t = np.atleast_1d(np.asarray(t, float))
    amplitude, omega = params[:3], params[3:]
    shape = np.where(omega[None, :] != 0.0, np.sin(omega[None, :] * t[:, None]), 1.0)
    return amplitude[None, :] * shape


def describe(params) -> str:
    params = np.asarray(params, float)
    on = [f"{n}={v:.4g}" for n, v in zip(PARAM_NAMES, params) if v != 0.0]
    return ", ".join(on) if on else "static press"
