"""Training the heart-motion forecasters: :func:`train` is the one entry point, for every kind.

It runs in the calling thread and is safe to call from a background thread; ``stop`` aborts it. The linear
models and the Fourier series fit in closed form; the networks (``heart.networks``, which brings torch in
only when one is trained) go through the one training loop, ``nn.training.fit``.
"""
from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Callable

import numpy as np

from palpation_ros.heart.config import PredictorConfig
from palpation_ros.heart.forecaster import Forecaster, Normaliser
from palpation_ros.heart.fourier import train_fourier
from palpation_ros.heart.linear import ARForecaster, HoldForecaster, VARForecaster
from palpation_ros.nn.training import MIN_IMPROVEMENT, fit

if TYPE_CHECKING:
    from palpation_ros.heart.networks import NetForecaster


def _fit_net(model: NetForecaster, x: np.ndarray, seed: int, stop: threading.Event | None,
             progress: Callable[[int, float], None] | None) -> NetForecaster:
    import torch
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
        return train_fourier(x, cfg.fourier_breathing_cycles_per_step, cfg.fourier_beat_cycles_per_step,
                             max_horizon, cfg.validation_fraction, cfg.selection_horizon_steps, cfg.window_steps)
    if kind in ("lstm", "tcn"):
        if len(x) < 2 * cfg.window_steps + max_horizon:
            raise ValueError(f"{kind}: too short: {len(x)} training samples for window {cfg.window_steps} and "
                             f"horizon {max_horizon}")
        import torch  # here, not at the top: a predictor node with AR or VAR starts without torch

        from palpation_ros.heart.networks import NetForecaster
        torch.manual_seed(seed)  # before the net is built: the seed sets its initial weights too
        return _fit_net(NetForecaster(kind, x.shape[1], max_horizon, cfg), x, seed, stop, progress)
    raise ValueError(f"unknown model {kind!r} (ar, var, fourier, lstm, tcn, hold)")
