"""Presses and slides on a surveyed surface, as the timed pad paths the follower's replay mode executes.

A **press** at a point of the top surface: the pad over it, ``lift_m`` out along the surface normal,
for ``dwell_s`` (the arm, a few millimetres behind its target after a travel, catches up: without
it the pad hit the surface at 70 mm/s and bounced for the whole hold); down along the normal at
``descend_speed_m_s`` to the indentation expected at the target force; held ``press_hold_s`` (the
replay's force regulation brings it to ``replay_force_target_n`` and the skin gives steady
readings); back up at the travel speed. A **slide** goes down at its start, along the line at the
indentation, and up at its end. Between touches the pad goes up, travels ``travel_clearance_m``
above the highest surface within ``travel_corridor_m`` of its way, waits ``dwell_s`` over the next
touch and only then goes down to it. The arm does not travel where the path says: at 50 mm/s the
replay's impedance left the pad 15 mm behind its target, off the straight line and 7 mm below it,
and a transfer planned ``lift_m`` over the highest point under the line cut into a dome's flank and
dragged the pad through it at 9-18 N (generator seed 5's phantom 2). So the transfer clears the
surface around the way, not just under it, and the pad catches up before it descends.

The pad presses along the local normal with its x axis as near ``pad_x`` (phantom frame) as the
tangent plane allows, whatever the path's direction. Poses are ``period_s`` apart. The executor
(``modes.requested_path`` over the same surface, in the rig and in the follower node) flags the
poses below the surface as pressing: the force regulation works there and nowhere else
(``control/path_tracking.py``).

The indentation is ``strain`` × the silicone's thickness under the point (its height over the
table): a column's strain at a given pressure is the same whatever its thickness, so one press
tells the others (``Indentation.observe``), and the regulation corrects what is left.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from palpation_ros.control.path_tracking import TimedPath
from palpation_ros.geometry import approach_frame


@dataclasses.dataclass(frozen=True)
class Touch:
    """One palpation: a press (``end_xy_m`` None) or a slide from ``start_xy_m`` to ``end_xy_m`` (phantom frame, m)."""

    start_xy_m: np.ndarray
    end_xy_m: np.ndarray | None = None

    @property
    def kind(self) -> str:
        return "press" if self.end_xy_m is None else "slide"


@dataclasses.dataclass(frozen=True)
class Motion:
    """Speeds and times of the paths (the ``examiner`` section's)."""

    lift_m: float
    travel_clearance_m: float
    travel_corridor_m: float
    travel_speed_m_s: float
    descend_speed_m_s: float
    slide_speed_m_s: float
    press_hold_s: float
    period_s: float
    dwell_s: float


class Indentation:
    """The indentation (m) to press to at a point: ``strain`` × thickness there, ``strain`` updated
    from the depths the force regulation settled at."""

    def __init__(self, strain: float):
        self.strain = strain

    def at(self, thickness_m: np.ndarray) -> np.ndarray:
        return self.strain * np.asarray(thickness_m)

    def observe(self, depth_m: np.ndarray, thickness_m: np.ndarray) -> None:
        """Settled indentations (m) at the target force and the thicknesses under them."""
        depth_m, thickness_m = np.asarray(depth_m, float), np.asarray(thickness_m, float)
        keep = (depth_m > 0) & (thickness_m > 0)
        if keep.any():
            self.strain = float(np.median(depth_m[keep] / thickness_m[keep]))


class _Path:
    """Phantom-frame pad positions and their times, built move by move from a start."""

    def __init__(self, start_m: np.ndarray, period_s: float):
        self.points, self.times, self.period_s = [np.asarray(start_m, float)], [0.0], period_s

    @property
    def here(self) -> np.ndarray:
        return self.points[-1]

    def line(self, to_m: np.ndarray, speed_m_s: float) -> None:
        """Straight to ``to_m`` at ``speed_m_s``, poses at most one period's travel apart."""
        to_m = np.asarray(to_m, float)
        length = float(np.linalg.norm(to_m - self.here))
        if length < 1e-6:
            return
        n = max(1, int(np.ceil(length / (speed_m_s * self.period_s))))
        self.along(self.here + np.linspace(0.0, 1.0, n + 1)[1:, None] * (to_m - self.here), speed_m_s)

    def along(self, points_m: np.ndarray, speed_m_s: float) -> None:
        """Through ``points_m`` (N, 3), each timed by its distance from the one before at ``speed_m_s``."""
        for point in np.atleast_2d(points_m):
            step = float(np.linalg.norm(point - self.here))
            if step < 1e-9:
                continue
            self.times.append(self.times[-1] + step / speed_m_s)
            self.points.append(point)

    def hold(self, duration_s: float) -> None:
        for _ in range(max(1, int(round(duration_s / self.period_s)))):
            self.times.append(self.times[-1] + self.period_s)
            self.points.append(self.here.copy())


def surface_points(surface, xy_m: np.ndarray, offset_m: np.ndarray | float) -> np.ndarray:
    """Phantom-frame points ``offset_m`` out of ``surface`` along its normal over ``xy_m`` (N, 2) (< 0: into it)."""
    xy_m = np.atleast_2d(xy_m)
    fields = surface.sample_fields(xy_m)
    return np.c_[xy_m, fields[0]] + np.reshape(offset_m, (-1, 1)) * fields[1:4].T


def highest_near(surface, from_xy_m: np.ndarray, to_xy_m: np.ndarray, corridor_m: float) -> float:
    """The highest surface (m, phantom frame) within ``corridor_m`` of the segment ``from_xy_m`` → ``to_xy_m``
    (sampled every millimetre along it, and around each sample at ``corridor_m`` and half of it in
    eight directions)."""
    from_xy_m, to_xy_m = np.asarray(from_xy_m, float), np.asarray(to_xy_m, float)
    length = float(np.linalg.norm(to_xy_m - from_xy_m))
    way = np.linspace(from_xy_m, to_xy_m, max(2, int(np.ceil(length / 0.001)) + 1))
    offsets = corridor_m * np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1], [0.5, 0], [-0.5, 0], [0, 0.5],
                                     [0, -0.5], [0.7, 0.7], [-0.7, 0.7], [0.7, -0.7], [-0.7, -0.7]])
    heights = surface.sample_fields((way[:, None, :] + offsets[None]).reshape(-1, 2))[0]
    return float(np.nanmax(heights))


def touch_path(surface, touches: list[Touch], start_m: np.ndarray, pad_x: np.ndarray, motion: Motion,
               indentation: Indentation) -> TimedPath:
    """One world-frame path through ``touches`` on ``surface`` (a ``SurveyedSurface``) from the pad
    at ``start_m`` (phantom frame: where the previous path ended, or the pad now)."""
    path = _Path(start_m, motion.period_s)
    for touch in touches:
        start = np.asarray(touch.start_xy_m, float)
        above = surface_points(surface, start, motion.lift_m)[0]
        ceiling = max(highest_near(surface, path.here[:2], above[:2], motion.travel_corridor_m)
                      + motion.travel_clearance_m, above[2])
        path.line(np.r_[path.here[:2], max(ceiling, path.here[2])], motion.travel_speed_m_s)
        path.line(np.r_[above[:2], ceiling], motion.travel_speed_m_s)
        path.hold(motion.dwell_s)
        path.line(above, motion.travel_speed_m_s)
        path.hold(motion.dwell_s)
        depth = float(indentation.at(surface.sample_fields(start[None])[5])[0])
        path.line(surface_points(surface, start, -depth)[0], motion.descend_speed_m_s)
        if touch.end_xy_m is None:
            path.hold(motion.press_hold_s)
            end = start
        else:
            end = np.asarray(touch.end_xy_m, float)
            n = max(1, int(np.ceil(np.linalg.norm(end - start) / (motion.slide_speed_m_s * motion.period_s))))
            xy = start + np.linspace(0.0, 1.0, n + 1)[1:, None] * (end - start)
            path.along(surface_points(surface, xy, -indentation.at(surface.sample_fields(xy)[5])),
                       motion.slide_speed_m_s)
        path.line(surface_points(surface, end, motion.lift_m)[0], motion.travel_speed_m_s)
    positions = np.array(path.points)
    fields = surface.sample_fields(positions[:, :2])
    hint = np.r_[pad_x, 0.0]
    rotations = np.array([approach_frame(normal, hint) for normal in fields[1:4].T])
    timed = TimedPath(np.array(path.times), positions, rotations)
    return timed.transformed(surface.rotation, surface.position_m)
