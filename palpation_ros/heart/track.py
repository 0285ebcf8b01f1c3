"""Tracking a moving point with the follower's pad: the pieces follower_arm's ``track`` mode and
``heart compensate`` share (no rclpy).

- :class:`PoiMapping`: the heart data's frame (mm, camera axes) into the follower's world (m): the point
  ``origin_mm`` lands on ``anchor_m`` (by default the ready pad pose, 4 cm above the phantom's centre,
  plus ``track_offset_above_ready_m``), axes kept, mm → m. The heart moves the pad a few mm about the
  anchor in free space; the mapping is a translation, so a tracking error means the same in both frames.
- :class:`DelayLine`: a real arm's actuation delay (the command acts ``delay_s`` after it is issued).
- :class:`TrackTarget`: the target path from the latest target points, each stamped with the time it
  is for: read at any time by linear interpolation between the neighbouring points (its slope the
  velocity feedforward), held at the newest point beyond it (a POI stamped with its sample time, i.e.
  no prediction, is always held: a zero-order hold at 25 Hz).
- :class:`Tracker`: follower_arm's track mode without rclpy: target points in, the delayed command out.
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
    """Target points (world, m) stamped with the time each is for; ``at(t)`` reads the path they make.

    Two points further apart than ``timeout_s`` (a gap in the stream) are not interpolated: the path
    holds the earlier one until the later one's time. ``stale(now)``: no point received for ``timeout_s``.
    """

    KEEP = 16  # points kept (0.64 s at 25 Hz): enough to cover any lead the predictor gives

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.points: collections.deque = collections.deque(maxlen=self.KEEP)  # (stamp s, position m)
        self.received_s = -math.inf

    @property
    def newest(self) -> tuple[float, np.ndarray] | None:
        return self.points[-1] if self.points else None

    def update(self, stamp_s: float, position_m: np.ndarray, received_s: float) -> bool:
        """Take a point stamped ``stamp_s``; False (ignored) if it is not newer than the newest one."""
        if self.points and stamp_s <= self.points[-1][0]:
            return False
        self.points.append((float(stamp_s), np.asarray(position_m, dtype=float)))
        self.received_s = received_s
        return True

    def stale(self, now_s: float) -> bool:
        return now_s - self.received_s > self.timeout_s

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(position m, velocity m/s) of the path at ``t_s``; None before the first point."""
        if not self.points:
            return None
        later_t, later = self.points[-1]
        if t_s >= later_t:
            return later, np.zeros(3)
        for earlier_t, earlier in reversed(self.points):
            if earlier_t <= t_s:
                if later_t - earlier_t > self.timeout_s:  # a gap: hold
                    return earlier, np.zeros(3)
                velocity = (later - earlier) / (later_t - earlier_t)
                return earlier + velocity * (t_s - earlier_t), velocity
            later_t, later = earlier_t, earlier
        return self.points[0][1], np.zeros(3)  # before the oldest kept point


class Tracker:
    """The track mode's command: the target path read at now + the actuation delay (when the command
    takes effect), through a delay line of that length (a real arm's response).

    ``add(stamp, point_mm, received)`` takes a target (heart frame, mm; the first one fixes the mapping
    onto ``anchor_m``); ``command(tick, now)`` is the (position m, velocity m/s) acting at controller
    time ``tick`` (None until the first command has come through the delay). ``tick`` is the arm's
    clock, ``now`` the stamps' (the same in lockstep).
    """

    def __init__(self, actuation_delay_s: float, target_timeout_s: float, anchor_m: np.ndarray):
        self.anchor_m = np.asarray(anchor_m, dtype=float)
        self.mapping: PoiMapping | None = None
        self.target = TrackTarget(target_timeout_s)
        self.delay = DelayLine(actuation_delay_s)

    def add(self, stamp_s: float, point_mm: np.ndarray, received_s: float) -> bool:
        if self.mapping is None:
            self.mapping = PoiMapping(np.asarray(point_mm, dtype=float), self.anchor_m)
        return self.target.update(stamp_s, self.mapping.to_world(point_mm), received_s)

    def command(self, tick_s: float, now_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        self.delay.push(tick_s, self.target.at(now_s + self.delay.delay_s))
        return self.delay.pop(tick_s)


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
