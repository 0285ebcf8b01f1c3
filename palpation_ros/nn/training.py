"""The one training loop, for every network of the project (path models, heart predictors).

The caller owns the data: ``batches(epoch)`` yields one loss per optimiser step (it draws its own
order and noise, so its random streams stay its own), and the loop steps the optimiser on each.
Without ``validation`` it runs all ``epochs``; with it, it stops once the validation loss has not
improved for ``patience`` epochs and keeps the best epoch's weights. ``stop`` (a threading.Event)
aborts between epochs, for a node training in a background thread.
"""
from __future__ import annotations

import copy
import dataclasses
import threading
from typing import TYPE_CHECKING, Callable, Iterable

import numpy as np

if TYPE_CHECKING:
    import torch

# Smaller improvements of the validation loss do not count: they are rounding, not learning.
MIN_IMPROVEMENT = 1e-7


class TrainingCancelled(RuntimeError):
    """Training was stopped through its ``stop`` event."""


@dataclasses.dataclass(frozen=True)
class Fit:
    epochs_run: int
    best_validation: float  # inf without validation


def fit(net: torch.nn.Module, optimiser: torch.optim.Optimizer, batches: Callable[[int], Iterable[torch.Tensor]],
        epochs: int, validation: Callable[[], float] | None = None, patience: int | None = None,
        clip_grad_norm: float | None = None, stop: threading.Event | None = None,
        progress: Callable[[int, float], None] | None = None) -> Fit:
    """Train ``net`` in place; ``progress(epoch, loss)`` after each epoch gets the validation loss, or
    without validation the mean training loss of the epoch's batches. The net is left in eval mode."""
    import torch  # here: the heart's AR and VAR import this module (for TrainingCancelled) without torch
    best, best_state, since, epoch = np.inf, None, 0, -1
    for epoch in range(epochs):
        if stop is not None and stop.is_set():
            raise TrainingCancelled(f"training stopped at epoch {epoch}")
        net.train()
        losses = []
        for loss in batches(epoch):
            optimiser.zero_grad()
            loss.backward()
            if clip_grad_norm is not None:
                torch.nn.utils.clip_grad_norm_(net.parameters(), clip_grad_norm)
            optimiser.step()
            losses.append(loss.item())
        net.eval()
        if validation is None:
            if progress is not None:
                progress(epoch, float(np.mean(losses)))
            continue
        with torch.no_grad():
            loss = float(validation())
        if progress is not None:
            progress(epoch, loss)
        if loss < best - MIN_IMPROVEMENT:
            best, best_state, since = loss, copy.deepcopy(net.state_dict()), 0
        else:
            since += 1
            if patience is not None and since >= patience:
                break
    if best_state is not None:
        net.load_state_dict(best_state)
    net.eval()
    return Fit(epoch + 1, best)
