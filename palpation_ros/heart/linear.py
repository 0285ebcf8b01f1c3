"""The linear heart-motion forecasters: hold the last sample, AR (seed Algorithm 1), and a least-squares VAR
on the POI and the APs (the interface and its stream base: ``heart.forecaster``; no torch).
"""
from __future__ import annotations

import numpy as np

from palpation_ros.heart.forecaster import Forecaster, Normaliser, Stream, series_targets


# ------------------------------------------------------------------------------------------- hold
class HoldForecaster(Forecaster):
    """No prediction: every horizon's forecast is the newest POI (the hold-last baseline)."""

    name = "hold"

    def __init__(self, n_inputs: int, max_horizon: int):
        super().__init__(n_inputs, max_horizon, window=1)

    def predict_series(self, x: np.ndarray) -> np.ndarray:
        x = self._check(x, "series")
        return np.repeat(x[:, None, :3], self.max_horizon, axis=1)

    def stream(self) -> "HoldStream":
        return HoldStream(self)


class HoldStream(Stream):
    def reset(self) -> None:
        pass

    def push(self, x):
        return np.repeat(np.asarray(x, float)[None, :3], self.model.max_horizon, axis=0)


# --------------------------------------------------------------------------------------------- AR
class ARForecaster(Forecaster):
    """Seed Algorithm 1 on each POI axis: x_t = Σ a_i x_{t−i} (train mean removed), recursive multi-step."""

    name = "ar"

    def __init__(self, n_inputs: int, max_horizon: int, order: int):
        super().__init__(n_inputs, max_horizon, order)
        self.order = order
        self.coef = np.zeros((3, order))  # coef[axis, i-1] = a_i
        self.mean = np.zeros(3)

    def fit(self, x: np.ndarray) -> "ARForecaster":
        x = self._check(x, "training data")
        p = self.order
        if len(x) < 2 * p + 1:
            raise ValueError(f"ar: too short: {len(x)} training samples for order {p} (need {2 * p + 1})")
        self.mean = x[:, :3].mean(axis=0)
        for axis in range(3):
            s = x[:, axis] - self.mean[axis]
            phi = np.stack([s[p - i: len(s) - i] for i in range(1, p + 1)], axis=1)  # rows: x_{t-1..t-p}
            self.coef[axis] = np.linalg.lstsq(phi, s[p:], rcond=None)[0]
        return self

    def _rollout(self, lags: np.ndarray) -> np.ndarray:
        """lags: M × 3 × p, newest first (centred). Returns M × H × 3 (centred)."""
        lags = lags.copy()
        out = np.empty((len(lags), self.max_horizon, 3))
        for k in range(self.max_horizon):
            nxt = np.einsum("map,ap->ma", lags, self.coef)
            out[:, k] = nxt
            lags = np.concatenate([nxt[:, :, None], lags[:, :, :-1]], axis=2)
        return out

    def predict_series(self, x: np.ndarray) -> np.ndarray:
        x = self._check(x, "series")
        s = x[:, :3] - self.mean
        n, p = len(s), self.order
        out = np.full((n, self.max_horizon, 3), np.nan)
        if n >= p:
            t = np.arange(p - 1, n)
            lags = np.stack([s[t - i] for i in range(p)], axis=2)  # M × 3 × p, newest first
            out[p - 1:] = self._rollout(lags) + self.mean
        return out

    def stream(self) -> "ARStream":
        return ARStream(self)


class ARStream(Stream):
    def reset(self) -> None:
        self.lags = np.zeros((3, self.model.order))  # newest first
        self.count = 0

    def push(self, x):
        m = self.model
        self.lags[:, 1:] = self.lags[:, :-1]
        self.lags[:, 0] = np.asarray(x, float)[:3] - m.mean
        self.count += 1
        if self.count < m.order:
            return None
        return m._rollout(self.lags[None])[0] + m.mean


# -------------------------------------------------------------------------------------------- VAR
class VARForecaster(Forecaster):
    """Least squares on the last ``order`` samples of every input (POI and APs), ridge-regularised.

    direct: one solve gives every horizon's increment poi[t+h] − poi[t]; recursive: the next sample of
    every input, fed back. Features are standardised with training statistics; the ridge is picked on
    the validation part of the training data and the model refitted on all of it.
    """

    name = "var"

    def __init__(self, n_inputs: int, max_horizon: int, order: int, multistep: str = "direct",
                 predict_increment: bool = True):
        super().__init__(n_inputs, max_horizon, order)
        self.order = order
        self.multistep = multistep
        self.predict_increment = predict_increment
        self.norm: Normaliser | None = None
        self.weights: np.ndarray | None = None
        self.ridge = 0.0

    def _features(self, z: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Rows for times t: the last ``order`` normalised samples, newest first, and a bias."""
        lags = [z[t - i] for i in range(self.order)]
        return np.hstack(lags + [np.ones((len(t), 1))])

    def fit(self, x: np.ndarray, ridges=(0.01, 0.1, 1.0, 10.0, 100.0), validation_fraction: float = 0.1):
        x = self._check(x, "training data")
        p = self.order
        if len(x) < p + self.max_horizon + 20:
            raise ValueError(f"var: too short: {len(x)} training samples for order {p} and horizon "
                             f"{self.max_horizon}")
        self.norm = Normaliser.fit(x)
        z = self.norm(x)
        y, valid = series_targets(x, self.multistep, self.max_horizon, self.predict_increment)
        valid = valid.all(axis=1)  # a row is used where all its targets are known
        t = np.arange(p - 1, len(x))
        t = t[valid[t]]
        a, yt = self._features(z, t), y[t]
        # Time-ordered split by target time: validation rows predict samples in the last fraction.
        n_fit = int(round(len(x) * (1 - validation_fraction)))
        reach = self.max_horizon if self.multistep == "direct" else 1
        fit_rows, val_rows = t + reach < n_fit, t >= n_fit
        best = (np.inf, ridges[0])
        for ridge in ridges:
            w = self._solve(a[fit_rows], yt[fit_rows], ridge)
            err = np.mean((a[val_rows] @ w - yt[val_rows]) ** 2)
            best = min(best, (err, ridge))
        self.ridge = float(best[1])
        self.weights = self._solve(a, yt, self.ridge)
        return self

    @staticmethod
    def _solve(a: np.ndarray, y: np.ndarray, ridge: float) -> np.ndarray:
        reg = ridge * np.eye(a.shape[1])
        reg[-1, -1] = 0.0  # no penalty on the bias
        return np.linalg.solve(a.T @ a + reg, a.T @ y)

    def _output(self, z_hist_rows: np.ndarray, last: np.ndarray) -> np.ndarray:
        """Feature rows M × F and the last raw samples M × C → M × H × 3 POI (mm)."""
        if self.multistep == "direct":
            out = (z_hist_rows @ self.weights).reshape(len(last), self.max_horizon, 3)
            return out + (last[:, None, :3] if self.predict_increment else 0.0)
        # recursive: keep a raw window and roll it forward
        raise AssertionError("recursive handled by _rollout")

    def _rollout(self, window: np.ndarray) -> np.ndarray:
        """window: M × p × C raw samples, oldest first → M × H × 3."""
        out = np.empty((len(window), self.max_horizon, 3))
        window = window.copy()
        for k in range(self.max_horizon):
            z = self.norm(window)
            feats = np.hstack([z[:, ::-1].reshape(len(window), -1), np.ones((len(window), 1))])
            step = feats @ self.weights
            nxt = step + (window[:, -1] if self.predict_increment else 0.0)
            out[:, k] = nxt[:, :3]
            window = np.concatenate([window[:, 1:], nxt[:, None]], axis=1)
        return out

    def predict_series(self, x: np.ndarray) -> np.ndarray:
        x = self._check(x, "series")
        n, p = len(x), self.order
        out = np.full((n, self.max_horizon, 3), np.nan)
        if n < p:
            return out
        t = np.arange(p - 1, n)
        if self.multistep == "direct":
            out[p - 1:] = self._output(self._features(self.norm(x), t), x[t])
        else:
            window = np.stack([x[t - p + 1 + i] for i in range(p)], axis=1)
            out[p - 1:] = self._rollout(window)
        return out

    def stream(self) -> "WindowStream":
        return WindowStream(self)


class WindowStream(Stream):
    """Ring buffer of the last ``window`` samples; each push costs one model evaluation on it."""

    def reset(self) -> None:
        self.buf = np.zeros((self.model.window, self.model.n_inputs))
        self.count = 0

    def push(self, x):
        self.buf[:-1] = self.buf[1:]
        self.buf[-1] = np.asarray(x, float)
        self.count += 1
        if self.count < self.model.window:
            return None
        m = self.model
        if isinstance(m, VARForecaster) and m.multistep == "direct":
            z = m.norm(self.buf)
            feats = np.concatenate([z[::-1].ravel(), [1.0]])
            return m._output(feats[None], self.buf[-1:])[0]
        return m.predict_series(self.buf)[-1]

