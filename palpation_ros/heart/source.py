"""The heart_motion_source's clock (no rclpy): when each sample of a series is stamped and published.

Sample k is *acquired* at ``start + (t_k − t_0)`` on the wall clock (its stamp: the time the camera saw
the POI there) and *published* ``sensing_delay_s`` later (what stereo reconstruction costs). With
``loop`` the series starts again one sample period after its last sample (stamps keep increasing; the
position jumps from the last sample back to the first, which the predictor sees as real motion).
"""
from __future__ import annotations

import math

from palpation_ros.heart.data import HeartSeries


class SourceSchedule:
    def __init__(self, series: HeartSeries, sensing_delay_s: float, loop: bool = False):
        if not (math.isfinite(sensing_delay_s) and sensing_delay_s >= 0):
            raise ValueError(f"heart source: sensing_delay_s must be finite and >= 0, got {sensing_delay_s!r}")
        self.series, self.sensing_delay_s, self.loop = series, float(sensing_delay_s), loop
        self.period_s = float(series.t_s[-1] - series.t_s[0]) + series.dt_s  # one pass, loop to loop
        self.start_s: float | None = None
        self.next = 0  # samples handed out so far, over every pass

    def start(self, now_s: float) -> None:
        """The first sample is acquired now."""
        self.start_s = now_s

    def stamp_s(self, count: int) -> float:
        """Acquisition time of the ``count``-th sample handed out (passes included)."""
        passes, k = divmod(count, self.series.n)
        return self.start_s + passes * self.period_s + float(self.series.t_s[k] - self.series.t_s[0])

    @property
    def done(self) -> bool:
        return not self.loop and self.next >= self.series.n

    def due(self, now_s: float) -> list[tuple[float, int]]:
        """(stamp s, sample index) of every sample whose publication time has come, oldest first."""
        if self.start_s is None:
            raise RuntimeError("heart source: start() the schedule first")
        out = []
        while not self.done and self.stamp_s(self.next) + self.sensing_delay_s <= now_s:
            out.append((self.stamp_s(self.next), self.next % self.series.n))
            self.next += 1
        return out
