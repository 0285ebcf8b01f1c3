"""An observer stream at a lower rate than the samples it comes from, without losing a peak.

The follower's contact wrench is sampled with every state (500 Hz) but published for the observers
(the recorder, the viewer, the operator's screen) at ``OBSERVER_RATE_HZ`` (``topics.py``). Taking every
fourth sample would miss a short press: a 4 ms spike of 14 N between two published samples would leave
the bag's largest contact force well below the run's. So each published sample is the strongest
(largest force norm) of the samples since the last one, with its own stamp: the bag's peak is the
500 Hz stream's peak, at the time it happened.
"""
from __future__ import annotations

import numpy as np


class PeakHold:
    """Keeps the strongest wrench offered since the last ``take``: ``offer`` each sample; when it says
    one is due (every ``every`` offers), ``take`` it and publish it. ``largest_n``: the strongest
    force offered so far (N), which the stream must hold too."""

    def __init__(self, every: int):
        self.every = every
        self.offers = 0
        self.peak_n = -1.0
        self.largest_n = 0.0
        self.held: tuple[object, np.ndarray] | None = None

    def offer(self, stamp, wrench: np.ndarray) -> bool:
        """Hold ``(stamp, wrench)`` if its force is the strongest since the last take; True when a
        sample is due to be published (every ``every`` offers)."""
        force_n = float(np.linalg.norm(wrench[:3]))
        if force_n > self.peak_n:
            self.peak_n, self.held = force_n, (stamp, wrench)
        self.largest_n = max(self.largest_n, force_n)
        self.offers += 1
        return self.offers % self.every == 0

    def take(self) -> tuple[object, np.ndarray]:
        """The held (stamp, wrench), and start a new window."""
        held, self.held, self.peak_n = self.held, None, -1.0
        return held
