"""The dual time-varying Fourier series (Yang et al., seed 001's ref. 14): breathing and the beat, each explicit.

The POI is a sum of two quasi-periodic components and an offset,

    p(t) = c + Σ_k a_k cos(k θ_r(t)) + b_k sin(k θ_r(t)) + Σ_l c_l cos(l θ_b(t)) + d_l sin(l θ_b(t)),

with θ_r = 2π f_r t (breathing) and θ_b = 2π f_b t (the beat) at the frequencies of the training part's
components (``settings.components``: the strongest peak below the heart band and in it; a recording
without breathing, like the phantom, has the beat alone). The coefficients (one set per axis) vary in
time: a Kalman filter follows them as a random walk of variance ``q`` per sample (in units of the
measurement noise), which also absorbs the slow phase drift of a wandering heart or breathing rate.
The H-step forecast is the current coefficients on the basis H samples ahead. The numbers of
harmonics and ``q`` are picked on the validation part of the training data at the compensation
horizon, and the filter starts from a least-squares fit of the coefficients on the training part.

The filter runs from the start of the history (like the LSTM's state): ``predict_series`` and the
stream agree sample for sample; ``window`` is the warm-up before the first prediction.
"""
from __future__ import annotations

import numpy as np

from palpation_ros.heart.metrics import rmse
from palpation_ros.heart.forecaster import Forecaster, Stream

BEAT_HARMONICS = (2, 4, 6, 8)
BREATHING_HARMONICS = (1, 2)
PROCESS_NOISE = (1e-3, 1e-2, 1e-1, 1.0, 10.0)  # per sample, in units of the measurement noise


class DualFourierForecaster(Forecaster):
    name = "fourier"
    windowed = False

    def __init__(self, n_inputs: int, max_horizon: int, cycles_per_step: tuple[float, ...],
                 harmonics: tuple[int, ...], q: float, warmup: int):
        super().__init__(n_inputs, max_horizon, warmup)
        self.cycles_per_step = tuple(float(f) for f in cycles_per_step)
        self.harmonics = tuple(int(k) for k in harmonics)
        self.q = float(q)
        self.w0 = np.zeros((self.n_basis, 3))
        self.noise_var = 1.0

    @property
    def n_basis(self) -> int:
        return 1 + 2 * sum(self.harmonics)

    def basis(self, index: np.ndarray) -> np.ndarray:
        """Rows φ(t) for sample indices ``index``."""
        t = np.asarray(index, dtype=float)[:, None]
        cols = [np.ones_like(t)]
        for f, k in zip(self.cycles_per_step, self.harmonics):
            angle = 2 * np.pi * f * t * np.arange(1, k + 1)
            cols += [np.cos(angle), np.sin(angle)]
        return np.hstack(cols)

    def fit(self, x: np.ndarray) -> "DualFourierForecaster":
        x = self._check(x, "training data")
        phi = self.basis(np.arange(len(x)))
        self.w0 = np.linalg.lstsq(phi, x[:, :3], rcond=None)[0]
        self.noise_var = float(max(np.mean((x[:, :3] - phi @ self.w0) ** 2), 1e-9))
        return self

    def _initial(self) -> tuple[np.ndarray, np.ndarray]:
        return self.w0.copy(), np.eye(self.n_basis)

    def _step(self, w: np.ndarray, p: np.ndarray, phi: np.ndarray, y: np.ndarray):
        """One Kalman update of the coefficients (shared gain: every axis has the same basis)."""
        p = p + self.q * np.eye(len(phi))
        gain = p @ phi / (phi @ p @ phi + 1.0)
        w = w + np.outer(gain, y - phi @ w)
        p = p - np.outer(gain, phi @ p)
        return w, p

    def _forecast(self, w: np.ndarray, index: int) -> np.ndarray:
        return self.basis(np.arange(index + 1, index + 1 + self.max_horizon)) @ w

    def predict_series(self, x: np.ndarray) -> np.ndarray:
        x = self._check(x, "series")
        out = np.full((len(x), self.max_horizon, 3), np.nan)
        phi = self.basis(np.arange(len(x)))
        w, p = self._initial()
        for t in range(len(x)):
            w, p = self._step(w, p, phi[t], x[t, :3])
            if t >= self.window - 1:
                out[t] = self._forecast(w, t)
        return out

    def stream(self) -> "DualFourierStream":
        return DualFourierStream(self)


class DualFourierStream(Stream):
    model: DualFourierForecaster

    def reset(self) -> None:
        self.w, self.p = self.model._initial()
        self.count = 0

    def push(self, x):
        m = self.model
        phi = m.basis(np.array([self.count]))[0]
        self.w, self.p = m._step(self.w, self.p, phi, np.asarray(x, float)[:3])
        self.count += 1
        if self.count < m.window:
            return None
        return m._forecast(self.w, self.count - 1)


def train_fourier(x: np.ndarray, breathing_cycles_per_step: float, beat_cycles_per_step: float,
                  max_horizon: int, validation_fraction: float, horizon: int, warmup: int) -> DualFourierForecaster:
    """Pick the harmonics and ``q`` on the validation part at ``horizon``; fit on all of ``x``.
    A breathing frequency of 0 leaves breathing out (the phantom)."""
    if not beat_cycles_per_step > 0:
        raise ValueError("fourier: the training part shows no beat to model (no component in the heart band)")
    n_fit = int(round(len(x) * (1 - validation_fraction)))
    horizon = min(horizon, max_horizon)
    if n_fit < warmup + horizon or len(x) - n_fit < horizon + 1:
        raise ValueError(f"fourier: too short: {len(x)} training samples for a warm-up of {warmup} and "
                         f"horizon {horizon}")
    cycles, grids = (beat_cycles_per_step,), [BEAT_HARMONICS]
    if breathing_cycles_per_step > 0:
        cycles, grids = (breathing_cycles_per_step, *cycles), [BREATHING_HARMONICS, *grids]
    targets = np.arange(n_fit, len(x))
    best = None
    for harmonics in np.array(np.meshgrid(*grids)).reshape(len(grids), -1).T:
        for q in PROCESS_NOISE:
            model = DualFourierForecaster(x.shape[1], horizon, cycles, tuple(harmonics), q, warmup)
            pred = model.fit(x[:n_fit]).predict_series(x)
            score = rmse(pred[targets - horizon, horizon - 1] - x[targets, :3])[0]
            if best is None or score < best[0]:
                best = (score, tuple(harmonics), q)
    _, harmonics, q = best
    return DualFourierForecaster(x.shape[1], max_horizon, cycles, harmonics, q, warmup).fit(x)
