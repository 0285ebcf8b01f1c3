"""Replaying a timed pad path on the follower: approach, track, press with a force ceiling, abort safely.

A ``TimedPath`` is the pad pose as a function of time (positions linear, orientations along the
geodesic between samples). ``PathReplay`` turns one path into a Cartesian target per physics tick:

- approaching: from where the pad is to pose 0, minimum-jerk, at ``approach_speed_m_per_s``;
- executing: the path's pose at t − start, lifted along +z (the contact normal of a flat top face)
  by a back-off that grows while the pad presses harder than ``force_ceiling_n``
  (``force_compliance_m_per_n`` per newton above it, relaxing in ``force_time_constant_s``), so a
  path learned a little too deep presses at the ceiling instead of deeper;
- following the surface (``replay_follow_surface``, a path built by ``modes.requested_path`` over a
  phantom): the back-off is along the pad's own axis (tilted to the local normal), and on the poses
  that press into the surface the depth is regulated toward ``force_target_n``, an integral action
  of ``force_gain_m_per_n_s`` bounded to ±``force_max_offset_m`` that relaxes back to the path in
  ``force_relax_s`` once the path leaves the surface: the same pattern presses a soft phantom
  deeper and a stiff one less, at the demonstrations' force;
- done: holds the last pose;
- aborted: the contact force exceeded ``force_limit_n`` (or the path was unusable): retreats
  ``retreat_height_m`` straight up in ``retreat_s`` and holds there.

The caller (the follower node, or any in-process user) turns the target into torques with
``control/cartesian.py``; time is the follower's physics clock, so a replay is the same whether the
loop runs faster or slower than the wall clock.
"""
from __future__ import annotations

import dataclasses
import json
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from palpation_ros.config import check_positive, from_params, param
from palpation_ros.control.cartesian import CartesianGains
from palpation_ros.geometry import matrix_from_quaternion

STATES = ("idle", "approaching", "executing", "done", "aborted")
MIN_APPROACH_S = 0.5  # even a pad already at pose 0 settles before the path starts


@dataclasses.dataclass(frozen=True)
class ReplayConfig:
    replay_path_period_s: float = param(0.05, "pose spacing of a path whose poses carry no increasing stamps (s)")
    # The path topic is latched, so a follower (re)started later still gets the last path: one stamped
    # longer ago than this is an old plan, not a request, and is not executed (s).
    replay_max_path_age_s: float = param(10.0, "a path whose header stamp is older than this on arrival is not "
                                               "executed (s)")
    replay_approach_speed_m_per_s: float = param(0.03, "speed of the move from the pad's pose to a path's first pose "
                                                       "(m/s)")
    replay_force_ceiling_n: float = param(8.0, "on contact, the pad backs off along +z while pressing harder than "
                                               "this (N)")
    replay_force_compliance_m_per_n: float = param(0.0003, "back-off per newton above the ceiling (m/N)")
    replay_force_time_constant_s: float = param(0.02, "time constant of the back-off (s)")
    replay_force_limit_n: float = param(15.0, "contact force above this aborts the path: retreat and hold (N)")
    # Surface following (see the module doc); off: the path is executed as given.
    replay_follow_surface: bool = param(False, "press along the phantom's local normal and regulate the depth of "
                                               "pressing poses toward replay_force_target_n "
                                               "(paths with kept orientations)")
    replay_force_target_n: float = param(3.5, "surface following: the contact force of the pressing poses (N)")
    replay_force_gain_m_per_n_s: float = param(0.005, "surface following: depth rate per newton of force error "
                                                      "(m/(N s))")
    replay_force_max_offset_m: float = param(0.008, "surface following: the regulated depth stays within this of the "
                                                    "path (m)")
    replay_force_relax_s: float = param(0.3, "surface following: off the surface the depth offset returns to 0 in "
                                             "this (s)")
    replay_retreat_height_m: float = param(0.03, "how far an aborted path retreats up (m)")
    replay_retreat_s: float = param(1.0, "duration of the retreat (s)")
    # Operational-space PD of control/cartesian.py (the exploration rig's gains).
    replay_stiffness_n_per_m: float = param(3000.0, "operational-space stiffness of the pad toward the path (N/m)")
    replay_damping_ns_per_m: float = param(90.0, "operational-space damping of the pad (N·s/m)")
    replay_rotational_stiffness_nm_per_rad: float = param(60.0, "rotational stiffness of the pad toward the path's "
                                                                "orientation (N·m/rad)")
    replay_rotational_damping_nms_per_rad: float = param(2.0, "rotational damping of the pad (N·m·s/rad)")
    replay_nullspace_stiffness_nm_per_rad: float = param(5.0, "null-space joint stiffness toward the rest posture "
                                                              "(N·m/rad)")
    replay_nullspace_damping_nms_per_rad: float = param(1.0, "null-space joint damping (N·m·s/rad)")

    def __post_init__(self):
        check_positive("follower replay", **{k: v for k, v in dataclasses.asdict(self).items()
                                             if k != "replay_follow_surface"})
        if self.replay_force_ceiling_n >= self.replay_force_limit_n:
            raise ValueError(f"replay_force_ceiling_n ({self.replay_force_ceiling_n} N) must be below "
                             f"replay_force_limit_n ({self.replay_force_limit_n} N)")

    @classmethod
    def from_params(cls, params: dict) -> "ReplayConfig":
        return from_params(cls, params, "follower replay")

    @property
    def gains(self) -> CartesianGains:
        return CartesianGains(self.replay_stiffness_n_per_m, self.replay_damping_ns_per_m,
                              self.replay_rotational_stiffness_nm_per_rad, self.replay_rotational_damping_nms_per_rad,
                              self.replay_nullspace_stiffness_nm_per_rad, self.replay_nullspace_damping_nms_per_rad)


class TimedPath:
    """Pad poses (world frame) at strictly increasing times from 0 (s)."""

    def __init__(self, times_s: np.ndarray, positions_m: np.ndarray, rotations: np.ndarray,
                 pressing: np.ndarray | None = None):
        self.times_s = np.asarray(times_s, dtype=float)
        self.positions_m = np.asarray(positions_m, dtype=float)
        self.rotations = np.asarray(rotations, dtype=float)
        # Per pose: does it press into the surface (the force regulation applies); None: unknown, never.
        self.pressing = None if pressing is None else np.asarray(pressing, dtype=bool)
        n = len(self.times_s)
        if self.pressing is not None and self.pressing.shape != (n,):
            raise ValueError(f"a path of {n} poses needs {n} pressing flags, got {self.pressing.shape}")
        if n == 0:
            raise ValueError("the path has no poses")
        if self.positions_m.shape != (n, 3) or self.rotations.shape != (n, 3, 3):
            raise ValueError(f"a path of {n} times needs ({n}, 3) positions and ({n}, 3, 3) rotations, got "
                             f"{self.positions_m.shape} and {self.rotations.shape}")
        for name, values in (("times", self.times_s), ("positions", self.positions_m), ("rotations", self.rotations)):
            bad = ~np.isfinite(values.reshape(n, -1)).all(axis=1)
            if bad.any():
                raise ValueError(f"path pose {int(np.argmax(bad))} has a non-finite value in its {name}")
        if self.times_s[0] != 0.0 or (np.diff(self.times_s) <= 0).any():
            raise ValueError("path times must start at 0 and strictly increase")

    @classmethod
    def from_poses(cls, positions_m, quaternions_xyzw, times_s=None, period_s: float = 0.05,
                   keep_rotation: np.ndarray | None = None, pressing: np.ndarray | None = None) -> "TimedPath":
        """Build from message-like data: ``times_s`` None (or not increasing) → ``i × period_s``; a
        quaternion of all zeros → ``keep_rotation`` (the pad's orientation when the path arrives; one
        (3, 3) for all poses, or (N, 3, 3), one per pose)."""
        positions_m = np.asarray(positions_m, dtype=float).reshape(-1, 3)
        quaternions = np.asarray(quaternions_xyzw, dtype=float).reshape(-1, 4)
        if times_s is not None:
            times_s = np.asarray(times_s, dtype=float) - float(times_s[0])
        if times_s is None or len(times_s) < 2 or (np.diff(times_s) <= 0).any():
            times_s = np.arange(len(positions_m)) * period_s
        rotations = []
        if keep_rotation is not None:
            keep_rotation = np.broadcast_to(np.asarray(keep_rotation, dtype=float), (len(quaternions), 3, 3))
        for i, quaternion in enumerate(quaternions):
            if not np.any(quaternion):
                if keep_rotation is None:
                    raise ValueError(f"path pose {i} has no orientation and there is none to keep")
                rotations.append(keep_rotation[i])
            else:
                try:
                    rotations.append(matrix_from_quaternion(quaternion))
                except ValueError as err:
                    raise ValueError(f"path pose {i}: {err}") from None
        return cls(times_s, positions_m, np.array(rotations).reshape(-1, 3, 3), pressing)

    def transformed(self, rotation: np.ndarray, translation_m: np.ndarray) -> "TimedPath":
        """The same path in the parent frame of (rotation, translation), e.g. phantom → world."""
        return TimedPath(self.times_s, self.positions_m @ np.asarray(rotation).T + translation_m,
                         np.asarray(rotation) @ self.rotations, self.pressing)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def __len__(self) -> int:
        return len(self.times_s)

    def pose(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(position m, rotation) at time ``t_s``, clamped to the ends."""
        if t_s <= 0.0:
            return self.positions_m[0], self.rotations[0]
        if t_s >= self.times_s[-1]:
            return self.positions_m[-1], self.rotations[-1]
        i = self._segment(t_s)
        u = (t_s - self.times_s[i]) / (self.times_s[i + 1] - self.times_s[i])
        position = self.positions_m[i] + u * (self.positions_m[i + 1] - self.positions_m[i])
        r0 = self.rotations[i]
        return position, r0 @ pin.exp3(u * pin.log3(r0.T @ self.rotations[i + 1]))

    def _segment(self, t_s: float) -> int:
        return int(np.searchsorted(self.times_s, t_s, side="right")) - 1

    def pressing_at(self, t_s: float) -> bool:
        """Whether the path presses into the surface at ``t_s``: either end of its segment does."""
        if self.pressing is None:
            return False
        i = min(max(self._segment(t_s), 0), len(self.times_s) - 1)
        return bool(self.pressing[i] or self.pressing[min(i + 1, len(self.times_s) - 1)])


class Target(NamedTuple):
    position_m: np.ndarray
    rotation: np.ndarray


def feedforward_velocity(previous: Target | None, target: Target, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The target's slope since the previous tick (m/s, rad/s), the Cartesian law's velocity feedforward;
    zero on the first tick."""
    if previous is None:
        return np.zeros(3), np.zeros(3)
    return ((target.position_m - previous.position_m) / dt_s,
            pin.log3(target.rotation @ previous.rotation.T) / dt_s)


def force_backoff_m(backoff_m: float, force_n: float, ceiling_n: float, compliance_m_per_n: float,
                    time_constant_s: float, dt_s: float) -> float:
    """The force ceiling's back-off (m, away from the surface) one tick on: it follows
    ``compliance_m_per_n`` per newton above ``ceiling_n`` through a first-order lag of
    ``time_constant_s``, so a pad pressing too hard yields instead of pressing deeper."""
    wanted = max(0.0, force_n - ceiling_n) * compliance_m_per_n
    return backoff_m + min(1.0, dt_s / time_constant_s) * (wanted - backoff_m)


def minimum_jerk(u: float) -> float:
    """0 → 1 with zero velocity and acceleration at both ends."""
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


class PathReplay:
    """One path's execution, from the pad pose at ``now_s`` (the follower's clock, s).

    ``requested_start_s``: when pose 0 should be reached (None = as soon as the approach ends).
    """

    def __init__(self, path: TimedPath, config: ReplayConfig, position_m: np.ndarray, rotation: np.ndarray,
                 now_s: float, requested_start_s: float | None = None):
        self.path, self.config = path, config
        self.from_position, self.from_rotation = np.array(position_m, dtype=float), np.array(rotation, dtype=float)
        distance = float(np.linalg.norm(path.positions_m[0] - self.from_position))
        self.approach_start_s = now_s
        self.approach_s = max(MIN_APPROACH_S, distance / config.replay_approach_speed_m_per_s)
        self.start_s = max(now_s + self.approach_s, requested_start_s or 0.0)
        self.state = "approaching"
        self.reason = ""
        self.backoff_m = 0.0
        self.press_offset_m = 0.0  # the force regulation's depth beyond the path's, along the pad axis
        self.max_force_n = 0.0
        self._retreat_from: tuple[float, Target] | None = None
        self._last = Target(self.from_position, self.from_rotation)

    @property
    def end_s(self) -> float:
        return self.start_s + self.path.duration_s

    def abort(self, now_s: float, reason: str) -> None:
        if self.state != "aborted":
            self.state, self.reason = "aborted", reason
            self._retreat_from = (now_s, self._last)

    def target(self, now_s: float, contact_force_n: float, dt_s: float) -> Target:
        """The pad target at ``now_s`` given the measured contact force magnitude (N)."""
        cfg = self.config
        if not np.isfinite(contact_force_n):
            self.abort(now_s, f"non-finite contact force {contact_force_n}")
        self.max_force_n = max(self.max_force_n, float(contact_force_n) if np.isfinite(contact_force_n) else 0.0)
        if self.state != "aborted" and contact_force_n > cfg.replay_force_limit_n:
            self.abort(now_s, f"contact force {contact_force_n:.2f} N above the {cfg.replay_force_limit_n:.1f} N limit")
        if self.state == "aborted":
            t0, last = self._retreat_from
            u = minimum_jerk((now_s - t0) / cfg.replay_retreat_s)
            return Target(last.position_m + [0.0, 0.0, u * cfg.replay_retreat_height_m], last.rotation)
        if now_s < self.start_s:
            self.state = "approaching"
            u = minimum_jerk((now_s - self.approach_start_s) / self.approach_s)
            goal, goal_rotation = self.path.pose(0.0)
            rotation = self.from_rotation @ pin.exp3(u * pin.log3(self.from_rotation.T @ goal_rotation))
            self._last = Target(self.from_position + u * (goal - self.from_position), rotation)
            return self._last
        self.state = "executing" if now_s <= self.end_s else "done"
        self.backoff_m = force_backoff_m(self.backoff_m, contact_force_n, cfg.replay_force_ceiling_n,
                                         cfg.replay_force_compliance_m_per_n, cfg.replay_force_time_constant_s, dt_s)
        position, rotation = self.path.pose(now_s - self.start_s)
        if not cfg.replay_follow_surface:
            self._last = Target(position + [0.0, 0.0, self.backoff_m], rotation)
            return self._last
        if self.state == "executing" and self.path.pressing_at(now_s - self.start_s):
            self.press_offset_m = float(np.clip(
                self.press_offset_m + cfg.replay_force_gain_m_per_n_s * dt_s * (cfg.replay_force_target_n - contact_force_n),
                -cfg.replay_force_max_offset_m, cfg.replay_force_max_offset_m))
        else:
            self.press_offset_m -= min(1.0, dt_s / cfg.replay_force_relax_s) * self.press_offset_m
        into = rotation[:, 2]  # the pad's z axis points into the surface
        self._last = Target(position + into * (self.press_offset_m - self.backoff_m), rotation)
        return self._last


def path_status(text: str, path_stamp_s: float, previous: dict) -> dict | None:
    """The state of the path named by its header stamp ``path_stamp_s`` after one /follower/path_status
    message (JSON text), or None when the message is about another path; ValueError if unreadable.

    ``start_s`` is ROS time converted from the follower's physics clock when it published: the
    conversion at the start of execution is the one the skin's samples are timed from, so it is
    kept from the first executing status (a follower that skips ticks later converts differently)."""
    status = json.loads(text)
    if not isinstance(status, dict) or abs(float(status.get("path_stamp_s", -1.0)) - path_stamp_s) >= 1e-6:
        return None
    if previous.get("state") in ("executing", "done"):
        status["start_s"] = previous["start_s"]
    return status
