"""A bag's pairing of readings and pad poses, done as the messages arrive (the live stiffness map, the examiner).

``record.load_record`` reads a whole bag and gives each tactile reading the pad pose, rotation and
velocity of the pose stream around its stamp (``record.pad_at_readings``). Each of those depends only
on the poses within ``SPEED_WINDOW_S`` / 2 of the reading and their neighbours, so ``LiveRecord``
holds the last ``keep_s`` of poses and hands out a reading once a pose later than its window has
come: the same numbers a bag of the same messages gives (tests/test_stiffness_map.py), a window's
half-width (25 ms) plus the pose stream's delivery after the reading.

A reading whose window reaches back before the poses still held came too late to be paired
exactly: it is dropped and counted (``late``), as are readings in a gap of the pose stream
(``record.timed_readings``) and non-finite messages (``rejected``).
"""
from __future__ import annotations

import numpy as np

from palpation_ros.examination.record import SPEED_WINDOW_S, TactileRecord, pad_at_readings, timed_readings

WINDOW_NS = int(SPEED_WINDOW_S / 2 * 1e9)


class LiveRecord:
    """Poses and (rows, cols, 3) readings in, stamped ns; ``take()`` the readings ready to pair, as a
    ``TactileRecord`` (world poses, times from the first reading taken)."""

    def __init__(self, rows: int, cols: int, keep_s: float = 2.0):
        self.shape = (rows, cols, 3)
        self.keep_ns = int(keep_s * 1e9)
        self.pose_ns: list[int] = []
        self.positions: list[np.ndarray] = []
        self.quaternions: list[np.ndarray] = []
        self.reading_ns: list[int] = []
        self.readings: list[np.ndarray] = []
        self.first_pose_ns: int | None = None   # while it is held, the stream's start is as a bag's
        self.origin_ns: int | None = None
        self.late = self.rejected = self.stalled = 0

    def pose(self, stamp_ns: int, position_m, quaternion_xyzw) -> None:
        position, quaternion = np.asarray(position_m, float), np.asarray(quaternion_xyzw, float)
        if not (np.isfinite(position).all() and np.isfinite(quaternion).all()):
            self.rejected += 1
            return
        if self.first_pose_ns is None:
            self.first_pose_ns = stamp_ns
        at = len(self.pose_ns)
        while at and self.pose_ns[at - 1] > stamp_ns:   # out of order: in its place, as a bag's sort puts it
            at -= 1
        self.pose_ns.insert(at, stamp_ns)
        self.positions.insert(at, position)
        self.quaternions.insert(at, quaternion)

    def reading(self, stamp_ns: int, readings) -> None:
        readings = np.asarray(readings, float).reshape(self.shape)
        if not np.isfinite(readings).all():
            self.rejected += 1
            return
        self.reading_ns.append(stamp_ns)
        self.readings.append(readings)

    def take(self) -> TactileRecord | None:
        """The readings whose pose window has closed, paired; None when there are none."""
        if not self.pose_ns or not self.reading_ns:
            return None
        pose_ns = np.asarray(self.pose_ns)
        reading_ns = np.asarray(self.reading_ns)
        ready = reading_ns + WINDOW_NS < pose_ns[-1]
        if not ready.any():
            return None
        taken = reading_ns[ready]
        readings = np.asarray(self.readings)[ready]
        self.reading_ns = list(reading_ns[~ready])
        self.readings = [r for r, keep in zip(self.readings, ~ready) if keep]
        # Before the stream's first pose a bag has no pose for a reading either; before the poses still
        # held, the window is not all here.
        held_from = pose_ns[0] if pose_ns[0] == self.first_pose_ns else pose_ns[0] + 2 * WINDOW_NS
        keep = taken >= held_from
        self.late += int(((taken < held_from) & (taken >= self.first_pose_ns)).sum())
        if len(pose_ns) >= 2 and keep.any():
            timed = timed_readings(pose_ns, taken[keep])
            self.stalled += int((~timed).sum())
            keep[np.flatnonzero(keep)[~timed]] = False
        record = None
        if len(pose_ns) >= 2 and keep.any():
            taken, readings = taken[keep], readings[keep]
            if self.origin_ns is None:
                self.origin_ns = int(taken[0])
            t, position, rotation, velocity = pad_at_readings(pose_ns, np.asarray(self.positions),
                                                              np.asarray(self.quaternions), taken, self.origin_ns)
            record = TactileRecord(t, readings, position, rotation, velocity)
        self._forget(int(pose_ns[-1]) - self.keep_ns)
        return record

    def _forget(self, before_ns: int) -> None:
        """Drop the poses older than ``before_ns`` (but two, the interpolation's ends)."""
        drop = max(0, int(np.searchsorted(self.pose_ns, before_ns)) - 2)
        if drop:
            del self.pose_ns[:drop], self.positions[:drop], self.quaternions[:drop]
