"""Settings from the data: what each recording's training part says the window, orders and TCN depth are.

A hand-tuned window fits one recording (seed 001: 35 samples for its phantom, 50 in vivo). Here every
setting is read from the training part of the recording at hand, and nothing from its test part:

- **components**: the peaks of the training POI's spectrum (detrended, Hann window, summed over the
  axes) that carry at least ``component_share_min`` of its power, with periods from two samples to a
  third of the training part (three cycles, or it is drift);
- **window** (networks): ``window_periods`` periods of the slowest component that matters, within
  ``window_steps_min … window_steps_max``; the TCN gets the fewest dilation levels (1, 2, 4, …) whose
  receptive field covers it, and the window then covers the receptive field (streaming stays exact);
- **AR and VAR orders**: ``order_periods`` multiples of each component's period (within
  ``order_min … order_max``) are the candidates; each is scored at the compensation horizon (the latency
  budget's H) on the last ``validation_folds`` blocks of ``validation_fraction`` of the training part,
  each block predicted by a fit on what precedes it; the best is kept and refitted on the whole
  training part;
- **ridge** (VAR) and **epochs** (networks): picked on that same validation part when the model is
  fitted (``var_ridges``; early stopping within ``*_max_epochs``, the best epoch's weights kept).

:func:`choose` returns the config with the chosen values and the reasons in words.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from palpation_ros.heart.config import PredictorConfig
from palpation_ros.heart.latency import LatencyBudget
from palpation_ros.heart.metrics import rmse

HEART_BAND_HZ = (0.5, 4.0)  # 30–240 beats per minute; slower components are breathing or drift


@dataclasses.dataclass(frozen=True)
class Component:
    period_s: float
    power_share: float

    @property
    def frequency_hz(self) -> float:
        return 1.0 / self.period_s


@dataclasses.dataclass(frozen=True)
class Settings:
    """The chosen config and why; ``validation_mm`` holds each candidate order's validation 3D RMSE."""

    cfg: PredictorConfig
    components: tuple[Component, ...]
    horizon_steps: int
    validation_mm: dict = dataclasses.field(default_factory=dict)   # kind → {order: mm}
    reasons: tuple[str, ...] = ()

    @property
    def slowest(self) -> Component | None:
        return max(self.components, key=lambda c: c.period_s) if self.components else None

    def as_dict(self) -> dict:
        c = self.cfg
        return {"components": [{"period_s": x.period_s, "power_share": x.power_share} for x in self.components],
                "window_steps": c.window_steps, "tcn_dilations": list(c.tcn_dilations),
                "tcn_receptive_field": c.tcn_receptive_field, "ar_order": c.ar_order, "var_order": c.var_order,
                "horizon_steps": self.horizon_steps,
                "validation_rmse_mm": {k: {str(o): v for o, v in d.items()} for k, d in self.validation_mm.items()},
                "reasons": list(self.reasons)}


def components(poi_mm: np.ndarray, dt_s: float, share_min: float) -> tuple[Component, ...]:
    """The spectral peaks of ``poi_mm`` (N × 3) holding at least ``share_min`` of its detrended power."""
    poi_mm = np.asarray(poi_mm, dtype=float)
    n = len(poi_mm)
    t = np.arange(n)
    trend = np.c_[np.ones(n), t]
    detrended = poi_mm - trend @ np.linalg.lstsq(trend, poi_mm, rcond=None)[0]
    pad = 8 * n
    power = (np.abs(np.fft.rfft(detrended * np.hanning(n)[:, None], pad, axis=0)) ** 2).sum(axis=1)
    freqs = np.fft.rfftfreq(pad, dt_s)
    bin_hz = 1.0 / (n * dt_s)
    lowest_hz = 3.0 * bin_hz  # three cycles in the training part
    total = power[freqs >= lowest_hz - bin_hz].sum()
    if not total > 0:
        return ()
    # Peaks at least a main lobe's half-width (two bins) apart; each one's share over its own ± one bin,
    # so a neighbour's main lobe does not count for it.
    peaks = _peaks(power, distance=2 * pad // n)
    found = []
    for p in peaks:
        f = freqs[p]
        if f < lowest_hz:
            continue
        share = power[np.abs(freqs - f) <= bin_hz].sum() / total
        if share >= share_min:
            found.append(Component(float(1.0 / f), float(share)))
    return tuple(sorted(found, key=lambda c: -c.period_s))


def _peaks(power: np.ndarray, distance: int) -> list[int]:
    """Local maxima of ``power``, the highest first, none within ``distance`` bins of a higher one
    (numpy alone: scipy.signal costs the predictor node seconds of start-up on a loaded machine)."""
    inner = np.flatnonzero((power[1:-1] > power[:-2]) & (power[1:-1] >= power[2:])) + 1
    kept: list[int] = []
    for i in inner[np.argsort(-power[inner], kind="stable")]:
        if all(abs(i - k) >= distance for k in kept):
            kept.append(int(i))
    return kept


def tcn_dilations_for(window_steps: int, kernel: int, max_steps: int) -> tuple[int, ...]:
    """The fewest dilation levels 1, 2, 4, … whose receptive field covers ``window_steps``, or the most
    whose field fits ``max_steps``."""
    levels = 1
    while 1 + (kernel - 1) * (2 ** levels - 1) < window_steps:
        if 1 + (kernel - 1) * (2 ** (levels + 1) - 1) > max_steps:
            break
        levels += 1
    return tuple(2 ** i for i in range(levels))


def _validation_rmse(kind: str, x: np.ndarray, cfg: PredictorConfig, horizon: int) -> float:
    """3D RMSE (mm) at ``horizon`` over ``validation_folds`` consecutive blocks at the end of ``x``, each
    ``validation_fraction`` long and predicted by a model fitted on all the samples before it (the
    last block is the networks' validation part; more blocks make a 60-sample score less noisy)."""
    from palpation_ros.heart.training import train

    n = len(x)
    block = int(round(n * cfg.validation_fraction))
    errors = []
    for fold in range(cfg.validation_folds, 0, -1):
        start, stop = n - fold * block, n - (fold - 1) * block
        model = train(kind, x[:start], cfg, horizon)
        predictions = model.predict_series(x[:stop])
        targets = np.arange(max(start, model.window - 1 + horizon), stop)
        errors.append(predictions[targets - horizon, horizon - 1] - x[targets, :3])
    return rmse(np.concatenate(errors))[0]


def choose(kind: str, x: np.ndarray, dt_s: float, cfg: PredictorConfig) -> Settings:
    """The settings for a ``kind`` model on training inputs ``x`` (N × C, mm, POI first); see the module."""
    x = np.asarray(x, dtype=float)
    horizon = max(1, LatencyBudget(cfg.sensing_delay_s, cfg.inference_s, cfg.ik_s, cfg.actuation_delay_s,
                                   cfg.interpolation_steps * dt_s).horizon_steps(dt_s))
    if not cfg.choose_settings:
        return Settings(cfg, (), horizon, reasons=("choose_settings is off: the params file's values",))
    found = components(x[:, :3], dt_s, cfg.component_share_min)
    reasons = ["components of the training part's spectrum (≥ {:.0f} % of its power): {}".format(
        100 * cfg.component_share_min,
        ", ".join(f"{c.period_s:.2f} s ({100 * c.power_share:.0f} %)" for c in found) or "none")]
    changes: dict = {}
    if found:
        slowest = max(c.period_s for c in found)
        window = int(math.ceil(cfg.window_periods * slowest / dt_s))
        why = f"{cfg.window_periods:g} × the slowest component's {slowest:.2f} s"
    else:
        window, why = cfg.window_steps, "no component: the default"
    window = min(max(window, cfg.window_steps_min), cfg.window_steps_max)
    if kind == "tcn":
        dilations = tcn_dilations_for(window, cfg.tcn_kernel, cfg.window_steps_max)
    elif cfg.tcn_receptive_field <= window:
        dilations = cfg.tcn_dilations
    else:  # the config stays valid (a TCN's field within the window) though no TCN is built from it
        dilations = tcn_dilations_for(window + 1, cfg.tcn_kernel, window)
    field = 1 + (cfg.tcn_kernel - 1) * sum(dilations)
    changes.update(window_steps=max(window, field), tcn_dilations=dilations)
    reasons.append(f"window {window} steps ({why}, within {cfg.window_steps_min}–{cfg.window_steps_max})"
                   + (f"; TCN dilations {dilations[0]}–{dilations[-1]} (receptive field {field}), window "
                      f"{changes['window_steps']}" if kind == "tcn" else ""))
    changes["selection_horizon_steps"] = horizon
    breathing = max((c for c in found if c.frequency_hz < HEART_BAND_HZ[0]), key=lambda c: c.power_share,
                    default=None)
    beat = max((c for c in found if HEART_BAND_HZ[0] <= c.frequency_hz <= HEART_BAND_HZ[1]),
               key=lambda c: c.power_share, default=None)
    if kind == "fourier":
        changes.update(fourier_breathing_cycles_per_step=breathing.frequency_hz * dt_s if breathing else 0.0,
                       fourier_beat_cycles_per_step=beat.frequency_hz * dt_s if beat else 0.0)
        reasons.append("fourier: the beat at " + (f"{beat.period_s:.2f} s" if beat else "none")
                       + ", breathing at " + (f"{breathing.period_s:.2f} s" if breathing else "none")
                       + f"; harmonics and q picked on the validation part at H = {horizon}")
    validation: dict = {}
    if kind in ("ar", "var"):
        periods = [c.period_s for c in found] or [cfg.window_steps * dt_s]
        candidates = sorted({min(max(int(round(m * p / dt_s)), cfg.order_min), cfg.order_max)
                             for p in periods for m in cfg.order_periods})
        scores = {}
        for order in candidates:
            try:
                scores[order] = _validation_rmse(kind, x, cfg.replace(**{f"{kind}_order": order}), horizon)
            except ValueError:  # too long an order for this training part
                continue
        if scores:
            best = min(scores, key=scores.get)
            changes[f"{kind}_order"] = best
            validation[kind] = scores
            reasons.append(f"{kind} order {best} ({best * dt_s:.2f} s): the best of "
                           + ", ".join(f"{o}: {v:.3f}" for o, v in scores.items())
                           + f" mm on the validation part at H = {horizon}")
    return Settings(cfg.replace(**changes), found, horizon, validation, tuple(reasons))
