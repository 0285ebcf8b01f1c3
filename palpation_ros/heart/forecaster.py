"""What every heart-motion forecaster shares: its interface, its streams' base, the normalisation and the targets.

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

The models: ``linear`` (hold, AR, VAR), ``fourier``, ``networks`` (LSTM, TCN); ``training.train`` fits any.
"""
from __future__ import annotations

import dataclasses

import numpy as np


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


def series_targets(x: np.ndarray, multistep: str, horizon: int, increment: bool) -> tuple[np.ndarray, np.ndarray]:
    """What a model learns at each time t of the series ``x`` (N × C, mm), and where that is known.

    direct: poi[t+h] − poi[t] for h = 1 … H (poi[t+h] without ``increment``), N × 3H, horizon-major, with
    validity N × H (t + h < N); recursive: the next sample of every input, x[t+1] − x[t] (x[t+1]), N × C,
    with validity N × 1 (t + 1 < N).
    """
    n = len(x)
    if multistep == "direct":
        out = np.zeros((n, horizon, 3))
        valid = np.zeros((n, horizon), dtype=bool)
        for h in range(1, horizon + 1):
            out[: n - h, h - 1] = x[h:, :3] - x[: n - h, :3]
            valid[: n - h, h - 1] = True
        if not increment:
            out = out + x[:, None, :3]
        return out.reshape(n, -1), valid
    nxt = np.zeros_like(x)
    nxt[:-1] = x[1:] - (x[:-1] if increment else 0.0)
    valid = np.ones((n, 1), dtype=bool)
    valid[-1] = False
    return nxt, valid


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
