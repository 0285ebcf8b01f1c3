"""The heart-motion networks: the LSTM (``nn.recurrent``) and the TCN (``nn.tcn``, Algorithm 3) as forecasters,
with their normalisation, decoding and streams (the interface: ``heart.forecaster``; training:
``heart.training``). This module imports torch; the linear models do not need it.
"""
from __future__ import annotations

import numpy as np
import torch

from palpation_ros.heart.config import PredictorConfig
from palpation_ros.heart.forecaster import Forecaster, Normaliser, Stream, series_targets
from palpation_ros.nn.recurrent import Recurrent
from palpation_ros.nn.stream import TCNStream
from palpation_ros.nn.tcn import TCN, algorithm3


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
            self.net = TCN(n_inputs, cfg.tcn_channels, algorithm3(cfg.tcn_kernel, cfg.tcn_dilations, cfg.tcn_dropout),
                           outputs=n_out)
        else:
            self.net = Recurrent("lstm", n_inputs, cfg.lstm_hidden, cfg.lstm_layers, outputs=n_out)
        self.norm: Normaliser | None = None
        self.out_scale = np.ones(n_out)
        self.out_mean = np.zeros(n_out)
        self.epochs_run = 0
        self.best_epoch = 0
        self.best_val_loss = np.inf

    # targets in network units ------------------------------------------------------------------
    def targets(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N × n_out raw targets, N × n_out validity)."""
        y, valid = series_targets(x, self.multistep, self.max_horizon, self.predict_increment)
        return y, np.repeat(valid, y.shape[1] // valid.shape[1], axis=1)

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
            state, states = None, []
            for t in range(n):
                _, state = self.net(z[t].view(1, 1, -1), state)
                states.append(state)
            state = tuple(torch.cat(parts, dim=1) for parts in zip(*states))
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

