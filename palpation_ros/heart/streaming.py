"""The live predictor: one sample in, one prediction out, with gaps and bad samples handled and counted.

``StreamingPredictor.update(sample)`` is what the heart_motion_predictor node calls per message. The
model assumes uniform sampling, so a late sample is a gap: up to ``max_gap_fill_steps`` missing samples
are filled by linear interpolation between the last sample and the new one (the model state stays warm);
a longer gap resets the model, which warms up again. Samples with NaN/Inf, or not newer than the last
one, are dropped. Everything is counted in ``stats`` and reported in each Prediction's ``status``.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from palpation_ros.heart.latency import interpolate_horizon
from palpation_ros.heart.forecaster import Forecaster

# A sample counts as late (a gap) when it comes more than this fraction of Δt after its expected time.
GAP_TOLERANCE = 0.5


@dataclasses.dataclass(frozen=True)
class Sample:
    t_s: float
    poi_mm: np.ndarray
    aux_mm: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class Prediction:
    """What ``update`` returns. ``position_mm`` is None while warming up or for a dropped sample."""

    t_s: float                       # time of the sample the prediction was made from
    status: str                      # ok | warming_up | gap_filled | reset_after_gap | dropped_nan | dropped_out_of_order
    horizon_steps: float
    position_mm: np.ndarray | None   # the POI predicted horizon_steps ahead (fractional: interpolated)
    target_t_s: float                # t_s + horizon_steps · Δt
    steps_mm: np.ndarray | None      # all integer-step predictions, K × 3
    missing_samples: int = 0         # samples missing before this one (a gap)
    inference_s: float = 0.0

    @property
    def valid(self) -> bool:
        return self.position_mm is not None


class StreamingPredictor:
    def __init__(self, model: Forecaster, dt_s: float, horizon_steps: float, max_gap_fill_steps: int = 3):
        if not dt_s > 0:
            raise ValueError(f"streaming predictor: dt_s must be > 0, got {dt_s}")
        if not 0 <= horizon_steps <= model.max_horizon:
            raise ValueError(f"streaming predictor: horizon {horizon_steps} steps is outside the model's "
                             f"0 … {model.max_horizon}")
        self.model = model
        self.dt_s = dt_s
        self.horizon_steps = float(horizon_steps)
        self.max_gap_fill_steps = int(max_gap_fill_steps)
        self.stream = model.stream()
        self.last_t: float | None = None
        self.last_x: np.ndarray | None = None
        self.stats = {"samples": 0, "predictions": 0, "gaps": 0, "filled_samples": 0, "resets": 0,
                      "dropped_nan": 0, "dropped_out_of_order": 0, "inference_s_max": 0.0,
                      "inference_s_mean": 0.0}

    def _vector(self, sample: Sample) -> np.ndarray:
        poi = np.asarray(sample.poi_mm, dtype=float).reshape(-1)
        if poi.shape != (3,):
            raise ValueError(f"sample at t = {sample.t_s}: POI must have 3 coordinates, got {poi.shape}")
        n_aux = self.model.n_inputs - 3
        if n_aux == 0:
            return poi
        if sample.aux_mm is None:
            raise ValueError(f"sample at t = {sample.t_s}: the model needs {n_aux // 3} auxiliary points, got none")
        aux = np.asarray(sample.aux_mm, dtype=float).reshape(-1)
        if aux.shape != (n_aux,):
            raise ValueError(f"sample at t = {sample.t_s}: expected {n_aux} auxiliary coordinates, got {aux.shape[0]}")
        return np.concatenate([poi, aux])

    def _dropped(self, sample: Sample, status: str) -> Prediction:
        self.stats[status] += 1
        return Prediction(float(sample.t_s), status, self.horizon_steps, None, math.nan, None)

    def reset(self) -> None:
        self.stream.reset()
        self.last_t = self.last_x = None

    def update(self, sample: Sample) -> Prediction:
        x = self._vector(sample)
        t = float(sample.t_s)
        if not (math.isfinite(t) and np.isfinite(x).all()):
            return self._dropped(sample, "dropped_nan")
        if self.last_t is not None and t <= self.last_t + 1e-9:
            return self._dropped(sample, "dropped_out_of_order")
        self.stats["samples"] += 1
        start = time.perf_counter()
        status, missing = "ok", 0
        if self.last_t is not None:
            steps = (t - self.last_t) / self.dt_s
            missing = max(0, int(round(steps)) - 1) if steps > 1 + GAP_TOLERANCE else 0
        if missing:
            self.stats["gaps"] += 1
            if missing <= self.max_gap_fill_steps:
                status = "gap_filled"
                for k in range(1, missing + 1):
                    self.stream.push(self.last_x + (x - self.last_x) * k / (missing + 1))
                self.stats["filled_samples"] += missing
            else:
                status = "reset_after_gap"
                self.stats["resets"] += 1
                self.stream.reset()
        steps_mm = self.stream.push(x)
        self.last_t, self.last_x = t, x
        elapsed = time.perf_counter() - start
        if steps_mm is None:
            return Prediction(t, "warming_up" if status == "ok" else status, self.horizon_steps, None, math.nan,
                              None, missing, elapsed)
        position = interpolate_horizon(x[:3], steps_mm, self.horizon_steps)
        n = self.stats["predictions"]
        self.stats["predictions"] = n + 1
        self.stats["inference_s_mean"] += (elapsed - self.stats["inference_s_mean"]) / (n + 1)
        self.stats["inference_s_max"] = max(self.stats["inference_s_max"], elapsed)
        return Prediction(t, status, self.horizon_steps, position, t + self.horizon_steps * self.dt_s, steps_mm,
                          missing, elapsed)
