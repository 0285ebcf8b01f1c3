"""Tracking a moving point with the follower's pad: the pieces follower_arm's ``track`` mode and
``heart compensate`` share (no rclpy).

- :class:`PoiMapping`: the heart data's frame (mm, camera axes) into the follower's world (m): the point
  ``origin_mm`` lands on ``anchor_m`` (by default the ready pad pose, 4 cm above the phantom's centre,
  plus ``track_offset_above_ready_m``), axes kept, mm → m. The heart moves the pad a few mm about the
  anchor in free space; the mapping is a translation, so a tracking error means the same in both frames.
- :class:`DelayLine`: a real arm's actuation delay (the command acts ``delay_s`` after it is issued).
- :class:`TrackTarget`: the newest target point held between its 25 Hz updates, with the slope of the
  last two as velocity feedforward (none once the stream is stale).
- :class:`TrackingScore`: the pad against the true POI, both at the POI's stamp (its sample time).
"""
from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

MM = 1e-3  # m per mm


@dataclasses.dataclass(frozen=True)
class PoiMapping:
    origin_mm: np.ndarray  # the heart-frame point that lands on the anchor (mm)
    anchor_m: np.ndarray   # where it lands in the follower's world (m)

    def to_world(self, mm: np.ndarray) -> np.ndarray:
        """Heart-frame points (… × 3, mm) in the follower's world (m)."""
        return np.asarray(self.anchor_m) + (np.asarray(mm, dtype=float) - np.asarray(self.origin_mm)) * MM


class DelayLine:
    """Values come out ``delay_s`` after they went in: ``push(t, v)``, then ``pop(t)`` returns the newest
    value pushed at or before ``t − delay_s`` (None until there is one)."""

    def __init__(self, delay_s: float):
        if not (math.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f"delay line: delay must be finite and >= 0 s, got {delay_s!r}")
        self.delay_s = float(delay_s)
        self.queue: collections.deque = collections.deque()
        self.current = None

    def push(self, t_s: float, value) -> None:
        self.queue.append((t_s, value))

    def pop(self, t_s: float):
        due = t_s - self.delay_s + 1e-9
        while self.queue and self.queue[0][0] <= due:
            self.current = self.queue.popleft()[1]
        return self.current

    def clear(self) -> None:
        self.queue.clear()
        self.current = None


class TrackTarget:
    """The newest target (world, m) and its velocity (m/s) from the last two targets' stamps.

    A target older than ``timeout_s`` (by the receiving clock) is held with zero velocity: the stream
    stopped, so the pad stops where it was sent last.
    """

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.position_m: np.ndarray | None = None
        self.velocity_m_per_s = np.zeros(3)
        self.stamp_s = -math.inf
        self.received_s = -math.inf

    def update(self, stamp_s: float, position_m: np.ndarray, received_s: float) -> bool:
        """Take a target stamped ``stamp_s``; False (ignored) if it is not newer than the last one."""
        position_m = np.asarray(position_m, dtype=float)
        if stamp_s <= self.stamp_s:
            return False
        if self.position_m is not None and not self.stale(received_s):  # the slope of two consecutive targets
            self.velocity_m_per_s = (position_m - self.position_m) / (stamp_s - self.stamp_s)
        else:
            self.velocity_m_per_s = np.zeros(3)
        self.position_m, self.stamp_s, self.received_s = position_m, stamp_s, received_s
        return True

    def stale(self, now_s: float) -> bool:
        return now_s - self.received_s > self.timeout_s

    def command(self, now_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(position m, velocity m/s) to send now; None before the first target."""
        if self.position_m is None:
            return None
        return self.position_m, (np.zeros(3) if self.stale(now_s) else self.velocity_m_per_s)


class TrackingScore:
    """Euclidean error (mm) of the pad against the true POI at the POI's sample time.

    ``record(t, pad)`` keeps the last ``keep_s`` of pad positions (world, m, on the stamp clock);
    ``score(stamp, truth)`` interpolates the pad at ``stamp`` and adds the error, if the pad history
    covers it and ``start_s <= stamp < end_s``.
    """

    def __init__(self, keep_s: float = 2.0, start_s: float = -math.inf, end_s: float = math.inf):
        self.keep_s, self.start_s, self.end_s = keep_s, start_s, end_s
        self.history: collections.deque = collections.deque()
        self.sum_sq = 0.0
        self.count = 0
        self.max_mm = 0.0

    def record(self, t_s: float, pad_m: np.ndarray) -> None:
        self.history.append((t_s, np.asarray(pad_m, dtype=float)))
        while self.history and self.history[0][0] < t_s - self.keep_s:
            self.history.popleft()

    def pad_at(self, t_s: float) -> np.ndarray | None:
        """The pad position at ``t_s`` (linear between records), None outside the kept history."""
        if not self.history or not self.history[0][0] <= t_s <= self.history[-1][0]:
            return None
        later = self.history[-1]
        for earlier in reversed(self.history):
            if earlier[0] <= t_s:
                if later[0] == earlier[0]:
                    return earlier[1]
                frac = (t_s - earlier[0]) / (later[0] - earlier[0])
                return (1 - frac) * earlier[1] + frac * later[1]
            later = earlier
        return None

    def score(self, stamp_s: float, truth_m: np.ndarray) -> float | None:
        """Add the error at ``stamp_s`` (mm) and return it; None if not scored."""
        if not self.start_s <= stamp_s < self.end_s:
            return None
        pad = self.pad_at(stamp_s)
        if pad is None:
            return None
        error_mm = float(np.linalg.norm(pad - np.asarray(truth_m))) / MM
        self.sum_sq += error_mm ** 2
        self.count += 1
        self.max_mm = max(self.max_mm, error_mm)
        return error_mm

    @property
    def rmse_mm(self) -> float:
        return math.sqrt(self.sum_sq / self.count) if self.count else math.nan
