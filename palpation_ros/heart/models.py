"""Heart-motion forecasters: AR (seed Algorithm 1), a least-squares VAR on POI + APs, LSTM and TCN.

Every model maps the history of the inputs ``x[0..t]`` (N × C, mm; POI in columns 0–2, then the APs when
``use_aux``) to the POI at ``t+1 … t+H`` (H = ``max_horizon``), in three equivalent ways that the tests
hold equal:

- ``predict_series(X)``: every prediction over a whole recorded series at once (evaluation);
- ``predict_window(history)``: one prediction from a window of history (the reference "full-window"
  inference; for the LSTM the window is the whole history since its state was reset);
- ``stream()``: an object whose ``push(x)`` takes one new sample and returns the prediction from the
  cached state (AR/VAR ring buffer, LSTM hidden state, TCN per-layer ring buffers of activations).

Multi-step: ``direct`` outputs all H horizons at once; ``recursive`` predicts the next sample of every
input and feeds it back (AR always works this way, as Algorithm 1). With ``predict_increment`` the
networks and the VAR learn ``x[t+h] − x[t]`` (normalised by its training spread) instead of ``x[t+h]``.
Inputs are normalised with training-set statistics only.

:func:`train` is the one entry point (safe to call from a background thread; ``stop`` aborts it).
"""
from __future__ import annotations

import dataclasses
import threading
from typing import Callable

import numpy as np

from palpation_ros.heart.config import PredictorConfig
from palpation_ros.nn.training import MIN_IMPROVEMENT, fit


@dataclasses.dataclass(frozen=True)
class Normaliser:
    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray) -> "Normaliser":
        std = x.std(axis=0)
        return cls(x.mean(axis=0), np.where(std > 1e-9, std, 1.0))

    def __call__(self, x):
        return (x - self.mean) / self.std


def direct_increments(x: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """(N × H × 3 targets poi[t+h] − poi[t], N × H validity mask t+h < N)."""
    n = len(x)
    out = np.zeros((n, horizon, 3))
    mask = np.zeros((n, horizon), dtype=bool)
    for h in range(1, horizon + 1):
        out[: n - h, h - 1] = x[h:, :3] - x[: n - h, :3]
        mask[: n - h, h - 1] = True
    return out, mask


class Forecaster:
    """Shared interface; see the module docstring."""

    name = "base"

    def __init__(self, n_inputs: int, max_horizon: int, window: int):
        self.n_inputs = n_inputs
        self.max_horizon = max_horizon
        self.window = window  # samples needed before the first valid prediction

    def _check(self, x: np.ndarray, what: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.n_inputs:
            raise ValueError(f"{self.name}: {what} must be T × {self.n_inputs} inputs, got shape {x.shape}")
        return x

    def predict_series(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def predict_window(self, history: np.ndarray) -> np.ndarray:
        history = self._check(history, "history")
        if len(history) < self.window:
            raise ValueError(f"{self.name}: history of {len(history)} samples, needs {self.window}")
        return self.predict_series(history[-self.window:] if self.windowed else history)[-1]

    windowed = True  # predictions depend on the last ``window`` samples only (False for the LSTM)

    def stream(self) -> "Stream":
        raise NotImplementedError


class Stream:
    """Per-sample inference with cached state over ``model``. ``push`` returns H × 3 (mm), or None while
    warming up; ``reset`` forgets the state (a new stream starts reset)."""

    def __init__(self, model):
        self.model = model
        self.reset()

    def push(self, x: np.ndarray) -> np.ndarray | None:
        raise NotImplementedError

    def reset(self) -> None:
        raise NotImplementedError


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

    def _targets(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N × K targets, N validity) in the units the solve uses."""
        n = len(x)
        if self.multistep == "direct":
            inc, mask = direct_increments(x, self.max_horizon)
            if not self.predict_increment:
                inc = inc + x[:, None, :3]
            return inc.reshape(n, -1), mask.all(axis=1)
        nxt = np.zeros_like(x)
        nxt[:-1] = x[1:] - (x[:-1] if self.predict_increment else 0.0)
        valid = np.ones(n, dtype=bool)
        valid[-1] = False
        return nxt, valid

    def fit(self, x: np.ndarray, ridges=(0.01, 0.1, 1.0, 10.0, 100.0), validation_fraction: float = 0.1):
        x = self._check(x, "training data")
        p = self.order
        if len(x) < p + self.max_horizon + 20:
            raise ValueError(f"var: too short: {len(x)} training samples for order {p} and horizon "
                             f"{self.max_horizon}")
        self.norm = Normaliser.fit(x)
        z = self.norm(x)
        y, valid = self._targets(x)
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


# ------------------------------------------------------------------------------- neural networks
def _torch():
    import torch
    return torch


def build_lstm(n_in: int, n_out: int, hidden: int, layers: int):
    torch = _torch()
    nn = torch.nn

    class LSTMNet(nn.Module):
        def __init__(self):
            super().__init__()
            self.lstm = nn.LSTM(n_in, hidden, layers, batch_first=True)
            self.head = nn.Linear(hidden, n_out)

        def forward(self, x, state=None):  # x: B × T × C
            y, state = self.lstm(x, state)
            return self.head(y), state

    return LSTMNet()


class NetForecaster(Forecaster):
    """A TCN or LSTM with its normalisation; outputs as described in the module docstring."""

    def __init__(self, kind: str, n_inputs: int, max_horizon: int, cfg: PredictorConfig):
        super().__init__(n_inputs, max_horizon, cfg.window_steps)
        self.name = kind
        self.cfg = cfg
        self.multistep = cfg.multistep(kind)
        self.predict_increment = cfg.predict_increment
        self.windowed = kind == "tcn"
        n_out = max_horizon * 3 if self.multistep == "direct" else n_inputs
        if kind == "tcn":
            from palpation_ros.nn.tcn import TCN, algorithm3
            self.net = TCN(n_inputs, cfg.tcn_channels, algorithm3(cfg.tcn_kernel, cfg.tcn_dilations, cfg.tcn_dropout),
                           outputs=n_out)
        else:
            self.net = build_lstm(n_inputs, n_out, cfg.lstm_hidden, cfg.lstm_layers)
        self.norm: Normaliser | None = None
        self.out_scale = np.ones(n_out)
        self.out_mean = np.zeros(n_out)
        self.epochs_run = 0
        self.best_epoch = 0
        self.best_val_loss = np.inf

    # targets in network units ------------------------------------------------------------------
    def targets(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N × n_out raw targets, N × n_out validity)."""
        n = len(x)
        if self.multistep == "direct":
            inc, mask = direct_increments(x, self.max_horizon)
            if not self.predict_increment:
                inc = inc + x[:, None, :3]
            return inc.reshape(n, -1), np.repeat(mask, 3, axis=1)
        y = np.zeros_like(x)
        y[:-1] = x[1:] - (x[:-1] if self.predict_increment else 0.0)
        mask = np.ones_like(y, dtype=bool)
        mask[-1] = False
        return y, mask

    def decode(self, y: np.ndarray, last: np.ndarray) -> np.ndarray:
        """Network output M × n_out and the last samples M × C → next value(s) in mm."""
        raw = y * self.out_scale + self.out_mean
        if self.multistep == "direct":
            raw = raw.reshape(len(y), self.max_horizon, 3)
            return raw + (last[:, None, :3] if self.predict_increment else 0.0)
        return raw + (last if self.predict_increment else 0.0)

    # inference -----------------------------------------------------------------------------------
    def _forward_all(self, z: np.ndarray) -> np.ndarray:
        """Outputs at every time of one normalised sequence (T × C) → T × n_out."""
        torch = _torch()
        with torch.no_grad():
            y = self.net(torch.as_tensor(z, dtype=torch.float32)[None])
            return (y if self.name == "tcn" else y[0])[0].double().numpy()

    def predict_series(self, x: np.ndarray) -> np.ndarray:
        x = self._check(x, "series")
        self.net.eval()
        n, w = len(x), self.window
        out = np.full((n, self.max_horizon, 3), np.nan)
        if n < w:
            return out
        y = self._forward_all(self.norm(x))
        if self.multistep == "direct":
            out[w - 1:] = self.decode(y, x)[w - 1:]
            return out
        out[w - 1:] = self._recursive(x, y)[w - 1:]
        return out

    def _recursive(self, x: np.ndarray, y_first: np.ndarray) -> np.ndarray:
        """Roll every time step's prediction forward H steps (batched over time steps)."""
        torch = _torch()
        n, h = len(x), self.max_horizon
        out = np.empty((n, h, 3))
        nxt = self.decode(y_first, x)  # N × C: the one-step prediction made at each t
        out[:, 0] = nxt[:, :3]
        if h == 1:
            return out
        if self.name == "tcn":
            w = self.window
            pad = np.vstack([np.repeat(x[:1] * 0 + self.norm.mean, w - 1, axis=0), x])  # zeros once normalised
            windows = np.stack([pad[t: t + w] for t in range(n)])  # N × w × C raw, oldest first
            with torch.no_grad():
                for k in range(1, h):
                    windows = np.concatenate([windows[:, 1:], nxt[:, None]], axis=1)
                    y = self.net(torch.as_tensor(self.norm(windows), dtype=torch.float32))[:, -1].double().numpy()
                    nxt = self.decode(y, windows[:, -1])
                    out[:, k] = nxt[:, :3]
            return out
        # LSTM: the state after each t, then all rollouts as one batch.
        with torch.no_grad():
            z = torch.as_tensor(self.norm(x), dtype=torch.float32)
            state, hs, cs = None, [], []
            for t in range(n):
                _, state = self.net(z[t].view(1, 1, -1), state)
                hs.append(state[0])
                cs.append(state[1])
            state = (torch.cat(hs, dim=1), torch.cat(cs, dim=1))
            for k in range(1, h):
                zt = torch.as_tensor(self.norm(nxt), dtype=torch.float32)[:, None]
                y, state = self.net(zt, state)
                nxt = self.decode(y[:, 0].double().numpy(), nxt)
                out[:, k] = nxt[:, :3]
        return out

    def stream(self) -> Stream:
        if self.name == "tcn":
            return TCNForecastStream(self)
        return LSTMStream(self)


class LSTMStream(Stream):
    """The LSTM's hidden and cell state carried from sample to sample."""

    def reset(self) -> None:
        self.state = None
        self.count = 0

    def push(self, x):
        torch = _torch()
        m = self.model
        x = np.asarray(x, float)
        with torch.no_grad():
            z = torch.as_tensor(m.norm(x), dtype=torch.float32).view(1, 1, -1)
            y, self.state = m.net(z, self.state)
            self.count += 1
            if self.count < m.window:
                return None
            first = m.decode(y[0].double().numpy(), x[None])
            if m.multistep == "direct":
                return first[0]
            out = np.empty((m.max_horizon, 3))
            out[0] = first[0, :3]
            state, nxt = self.state, first
            for k in range(1, m.max_horizon):
                zt = torch.as_tensor(m.norm(nxt), dtype=torch.float32).view(1, 1, -1)
                y, state = m.net(zt, state)
                nxt = m.decode(y[0].double().numpy(), nxt)
                out[k] = nxt[0, :3]
            return out


class TCNForecastStream(Stream):
    """The shared TCN stream (``palpation_ros.nn.stream``: one pass over the layers per sample, float64)
    between the forecaster's normalisation and decoding. Zeros before the first sample are the causal
    padding, so once the receptive field is inside the window the output is the window inference's."""

    def __init__(self, model: NetForecaster):
        from palpation_ros.nn.stream import TCNStream
        self.model = model
        self.tcn = TCNStream(model.net)

    def reset(self) -> None:
        self.tcn.reset()

    def push(self, x):
        m = self.model
        x = np.asarray(x, float)
        y = self.tcn.step(m.norm(x))
        if self.tcn.count < m.window:
            return None
        first = m.decode(y, x[None])
        if m.multistep == "direct":
            return first[0]
        out = np.empty((m.max_horizon, 3))
        out[0] = first[0, :3]
        ahead, nxt = self.tcn.copy(), first[0]  # the rollout feeds predictions to a copy of the state
        for k in range(1, m.max_horizon):
            nxt = m.decode(ahead.step(m.norm(nxt)), nxt[None])[0]
            out[k] = nxt[:3]
        return out


# ------------------------------------------------------------------------------------- training
def _fit_net(model: NetForecaster, x: np.ndarray, seed: int, stop: threading.Event | None,
             progress: Callable[[int, float], None] | None) -> NetForecaster:
    torch = _torch()
    cfg = model.cfg
    rng = np.random.default_rng(seed)
    n, w = len(x), model.window
    model.norm = Normaliser.fit(x)
    z = model.norm(x)
    y_raw, mask = model.targets(x)
    # Targets normalised by their training spread (increments at h=1 are far smaller than at h=20).
    spread = np.array([y_raw[mask[:, j], j].std() for j in range(y_raw.shape[1])])
    model.out_scale = np.where(spread > 1e-9, spread, 1.0)
    model.out_mean = (np.zeros(y_raw.shape[1]) if model.predict_increment
                      else np.array([y_raw[mask[:, j], j].mean() for j in range(y_raw.shape[1])]))
    y = np.where(mask, (y_raw - model.out_mean) / model.out_scale, 0.0)
    # Which target sample each output refers to, to split training and validation by target time.
    if model.multistep == "direct":
        reach = np.tile(np.repeat(np.arange(1, model.max_horizon + 1), 3), (n, 1))
    else:
        reach = np.ones_like(y, dtype=int)
    target_t = np.arange(n)[:, None] + reach
    n_fit = int(round(n * (1 - cfg.validation_fraction)))
    warm = (np.arange(n) >= w - 1)[:, None]
    fit_mask = mask & warm & (target_t < n_fit)
    val_mask = mask & warm & (target_t >= n_fit)
    if not fit_mask.any() or not val_mask.any():
        raise ValueError(f"{model.name}: too short: {n} training samples leave no training or validation "
                         f"targets for window {w} and horizon {model.max_horizon}")
    zt = torch.as_tensor(z, dtype=torch.float32)
    yt = torch.as_tensor(y, dtype=torch.float32)
    fm = torch.as_tensor(fit_mask, dtype=torch.float32)
    vm = torch.as_tensor(val_mask, dtype=torch.float32)

    def masked(pred, target, m):
        return ((pred - target) ** 2 * m).sum() / m.sum().clamp(min=1.0)

    if model.name == "tcn":
        ends = np.flatnonzero(fit_mask.any(axis=1))  # windows ending at t
        windows = torch.stack([zt[t - w + 1: t + 1] for t in ends])  # B × w × C

        def batches(epoch: int):
            order = rng.permutation(len(ends))
            for i in range(0, len(order), cfg.tcn_batch):
                idx = order[i: i + cfg.tcn_batch]
                yield masked(model.net(windows[idx])[:, -1], yt[ends[idx]], fm[ends[idx]])

        opt = torch.optim.Adam(model.net.parameters(), lr=cfg.tcn_lr)
        options = dict(epochs=cfg.tcn_max_epochs, patience=cfg.tcn_patience)
    else:
        def batches(epoch: int):
            # Stateful truncated BPTT over the whole training sequence, window-length chunks.
            state = None
            for start in range(0, n, w):
                pred, state = model.net(zt[None, start: start + w], state)
                state = tuple(s.detach() for s in state)
                m = fm[start: start + w]
                if m.sum() > 0:
                    yield masked(pred[0], yt[start: start + w], m)

        opt = torch.optim.Adam(model.net.parameters(), lr=cfg.lstm_lr, weight_decay=cfg.lstm_weight_decay)
        options = dict(epochs=cfg.lstm_max_epochs, patience=cfg.lstm_patience, clip_grad_norm=1.0)

    def validation() -> float:
        out = model.net(zt[None])[0] if model.name == "tcn" else model.net(zt[None])[0][0]
        return float(masked(out, yt, vm))

    kept = [np.inf, 0]  # the best validation loss so far and its epoch (fit's rule: better by MIN_IMPROVEMENT)

    def track(epoch: int, loss: float) -> None:
        if loss < kept[0] - MIN_IMPROVEMENT:
            kept[:] = [loss, epoch + 1]
        if progress is not None:
            progress(epoch, loss)

    result = fit(model.net, opt, batches, validation=validation, stop=stop, progress=track, **options)
    model.epochs_run, model.best_val_loss = result.epochs_run, result.best_validation
    model.best_epoch = kept[1]  # the epoch whose weights are kept
    return model


def train(kind: str, x: np.ndarray, cfg: PredictorConfig, max_horizon: int, seed: int = 0,
          stop: threading.Event | None = None, progress: Callable[[int, float], None] | None = None) -> Forecaster:
    """Fit a forecaster of ``kind`` (ar, var, fourier, lstm, tcn; hold fits nothing) on training inputs ``x`` (N × C, mm).

    ``x`` holds the POI alone, or the POI then the APs (``cfg.use_aux``; AR always uses the POI only).
    Runs in the calling thread (torch releases the GIL in its kernels, so a node can call it from a
    background thread); ``stop`` (a threading.Event) aborts between epochs with TrainingCancelled;
    ``progress(epoch, validation_loss)`` is called after each epoch of the networks.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] < 3 or x.shape[1] % 3:
        raise ValueError(f"{kind}: training inputs must be N × 3k (POI first), got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError(f"{kind}: NaN/Inf in the training inputs")
    if max_horizon < 1:
        raise ValueError(f"{kind}: max_horizon must be >= 1, got {max_horizon}")
    if kind == "hold":
        return HoldForecaster(x.shape[1], max_horizon)
    if kind == "ar":
        return ARForecaster(x.shape[1], max_horizon, cfg.ar_order).fit(x)
    if kind == "var":
        model = VARForecaster(x.shape[1], max_horizon, cfg.var_order, cfg.var_multistep, cfg.predict_increment)
        return model.fit(x, tuple(cfg.var_ridges), cfg.validation_fraction)
    if kind == "fourier":
        from palpation_ros.heart.fourier import train_fourier
        return train_fourier(x, cfg.fourier_breathing_cycles_per_step, cfg.fourier_beat_cycles_per_step,
                             max_horizon, cfg.validation_fraction, cfg.selection_horizon_steps, cfg.window_steps)
    if kind in ("lstm", "tcn"):
        if len(x) < 2 * cfg.window_steps + max_horizon:
            raise ValueError(f"{kind}: too short: {len(x)} training samples for window {cfg.window_steps} and "
                             f"horizon {max_horizon}")
        _torch().manual_seed(seed)  # before the net is built: the seed sets its initial weights too
        return _fit_net(NetForecaster(kind, x.shape[1], max_horizon, cfg), x, seed, stop, progress)
    raise ValueError(f"unknown model {kind!r} (ar, var, fourier, lstm, tcn, hold)")
