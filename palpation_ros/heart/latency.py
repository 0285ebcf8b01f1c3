"""Latency alignment (seed §4.4): the prediction horizon that cancels the end-to-end delay.

τ_total = sensing + inference + IK + actuation (+ transport, when the predictor runs at the other site
than the source and the follower: the samples' way to it and the predictions' way back, measured
from the stamps); H = round(τ_total / Δt) whole samples, or the fractional
horizon τ_total / Δt served by interpolating between the neighbouring integer-step predictions (§4.4.2).
A follower that interpolates between consecutive 25 Hz targets (instead of holding each) reads the
target path one sample period behind the newest target, so its chain has one more part,
``interpolation_s`` = Δt (0 in the seed's budget).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class LatencyBudget:
    """Measured parts of the delay chain, in s."""

    sensing_s: float
    inference_s: float
    ik_s: float
    actuation_s: float
    interpolation_s: float = 0.0
    transport_s: float = 0.0  # over a link: there (measured one way) and back (taken as the same)

    def __post_init__(self):
        for name, value in dataclasses.asdict(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"latency budget: {name} must be finite and >= 0, got {value!r}")

    @property
    def total_s(self) -> float:
        return self.sensing_s + self.inference_s + self.ik_s + self.actuation_s + self.interpolation_s + self.transport_s

    def horizon_steps(self, dt_s: float) -> int:
        return horizon_steps(self.total_s, dt_s)

    def fractional_horizon(self, dt_s: float) -> float:
        return fractional_horizon(self.total_s, dt_s)


def fractional_horizon(total_s: float, dt_s: float) -> float:
    if not (dt_s > 0 and math.isfinite(dt_s)):
        raise ValueError(f"sample period must be > 0 s, got {dt_s!r}")
    if not (total_s >= 0 and math.isfinite(total_s)):
        raise ValueError(f"total latency must be >= 0 s, got {total_s!r}")
    return total_s / dt_s


def horizon_steps(total_s: float, dt_s: float) -> int:
    """H = round(τ_total / Δt), halves rounded up (not Python's round-half-to-even)."""
    return int(math.floor(fractional_horizon(total_s, dt_s) + 0.5))


def interpolate_horizon(last: np.ndarray, predictions: np.ndarray, horizon: float) -> np.ndarray:
    """The position ``horizon`` samples ahead (may be fractional) from integer-step predictions.

    ``last`` is the newest measurement (horizon 0), ``predictions[k-1]`` the k-step-ahead prediction,
    k = 1 … K. Linear between the neighbouring steps; ValueError beyond K or below 0.
    """
    predictions = np.asarray(predictions, dtype=float)
    if not 0.0 <= horizon <= len(predictions):
        raise ValueError(f"horizon {horizon:.3f} steps is outside the predicted 0 … {len(predictions)} steps")
    path = np.vstack([np.asarray(last, dtype=float)[None, :predictions.shape[1]], predictions])
    lo = int(math.floor(horizon))
    if lo >= len(predictions):
        return path[-1].copy()
    frac = horizon - lo
    return (1.0 - frac) * path[lo] + frac * path[lo + 1]


class LinkTransport:
    """The heart samples' one-way time over the link between the sites, from their stamps.

    A sample is stamped by the source's clock (the robot site's) and arrives on ours (the console's),
    so its time on the way is arrival − (stamp − offset), ``offset`` being how far the source's clock
    is ahead of ours (``sites/peer_clock.py`` estimates it from pings). While the offset is unknown
    nothing is added: the figure is unknown, not wrong. The median of the last ``window`` samples,
    so one late sample does not move H.
    """

    def __init__(self, window: int = 50):
        self.window = window
        self.samples: list[float] = []

    def add(self, arrival_s: float, stamp_s: float, offset_s: float | None) -> None:
        if offset_s is None:
            return
        self.samples = (self.samples + [arrival_s - (stamp_s - offset_s)])[-self.window:]

    def one_way_s(self) -> float | None:
        return float(np.median(self.samples)) if self.samples else None

    def transport_s(self) -> float | None:
        """There and back: the samples' way here and the predictions' way to the follower (taken as equal)."""
        one_way = self.one_way_s()
        return None if one_way is None else 2.0 * max(one_way, 0.0)
