"""The follower's three modes, each a plain object with one ``step`` from the arm's state, the
mode's inputs and time to the joint torque it commands (N·m, without gravity: the arm adds it).

- ``TeleopMode``: PD toward the leader's joints (seed 000 Eq. 1); while the leader's stream is stale
  or missing, a hold of the joints where they were; a smooth rejoin when it returns; replay's force
  ceiling and abort.
- ``ReplayMode``: a timed pad path (``control/path_tracking.PathReplay``: approach, force ceiling,
  abort and retreat), tracked by the Cartesian law with the path's slope as velocity feedforward;
  without a path it holds the pad where it was.
- ``TrackMode``: the pad follows a moving point (the heart's POI) through the track law of
  ``heart/track.py`` (target read at now + the actuation delay, then a delay line of that length).

The follower node, the lockstep rigs and the exploration rig all step these same objects; time is
the caller's physics clock (s), so a mode runs the same in lockstep and in the ROS graph. ``state``
is the arm's ``robots.arm_sim.ArmState``.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from palpation_ros.control.cartesian import CartesianGains, cartesian_tracking_torque
from palpation_ros.control.path_tracking import (PathReplay, ReplayConfig, Target, TimedPath, feedforward_velocity,
                                                 force_backoff_m, minimum_jerk)
from palpation_ros.control.teleop import FollowerGains, follower_pd_torque
from palpation_ros.geometry import approach_frame
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.topics import PHANTOM_FRAME, WORLD_FRAME


class TeleopMode:
    """Eq. 1 toward the latest leader state; ``holding`` while it is older than ``leader_timeout_s``;
    a force guard over both.

    While holding, the follower keeps the joint position it had when the stream went stale (PD toward
    it, no velocity): it neither chases an old leader pose nor lets the phantom push the pad away.
    When the stream returns after a hold of ``rejoin_after_s`` or longer, the leader may be far from
    there (a lost link: the leader moved on), so the follower rejoins it smoothly: its target is the
    leader's, plus the gap between the hold's target and the leader at that moment, the gap closing
    on a minimum-jerk profile over ``rejoin_s`` or longer if the gap needs it to stay under
    ``rejoin_speed_rad_per_s``. Right after the stream returns it thus moves as the leader does, not
    faster. After a shorter hiccup (a stalled process) it follows at once: the leader is still close,
    and a second of blending would only make it lag.

    The force guard is replay's (``control/path_tracking.py``), in joint space: above
    ``force_ceiling_n`` the target is shifted so that the pad backs off straight up (the back-off
    through the Jacobian's pseudo-inverse); above ``force_limit_n``, or with a non-finite force, the
    follower ``aborted``: it stops following, retreats ``retreat_height_m`` straight up over
    ``retreat_s`` and holds there. It follows again (by the rejoin above) once the retreat is over,
    the force is below the ceiling and the leader's pad, by ``pad_height_m(q)``, is
    ``reengage_height_m`` above where it was at the abort: the operator lifted the hand away. The
    rejoin then brings the follower down onto the leader over ``rejoin_s`` or longer. Without
    ``pad_height_m`` an abort holds until ``reset``.
    """

    def __init__(self, gains: FollowerGains, pad_height_m: Callable[[np.ndarray], float] | None = None):
        self.gains = gains
        self.pad_height_m = pad_height_m
        self.holding = True
        self.holds = 0  # how many times a stale stream made it hold
        self.hold_q: np.ndarray | None = None
        self.hold_since_s = 0.0
        self.rejoin: tuple[float, float, np.ndarray] | None = None  # (start s, duration s, gap q_hold − q_leader rad)
        self.backoff_m = 0.0  # the force ceiling's, straight up
        self.aborts = 0
        self.abort_reason = ""  # empty: not aborted
        # (start s, q at the abort, Δq of the retreat, the hand's height at the abort m)
        self._retreat: tuple[float, np.ndarray, np.ndarray, float] | None = None
        self._last_step_s: float | None = None

    @property
    def aborted(self) -> bool:
        return bool(self.abort_reason)

    def reset(self) -> None:
        """Clear an abort: the next fresh leader state is rejoined smoothly from the retreat's pose."""
        if self.aborted:
            _, q, up, _ = self._retreat
            self.abort_reason, self._retreat = "", None
            self.holding, self.holds, self.rejoin = True, self.holds + 1, None
            self.hold_q, self.hold_since_s = q + up, -np.inf  # a hold long enough to end in a rejoin

    def step(self, state, leader_q: np.ndarray | None, leader_dq: np.ndarray | None,
             leader_age_s: float, now_s: float = 0.0, contact_force_n: float = 0.0) -> np.ndarray:
        g = self.gains
        if not self.aborted and not (np.isfinite(contact_force_n) and contact_force_n <= g.force_limit_n):
            self.abort(state, leader_q, now_s,
                       f"contact force {contact_force_n:.2f} N above the {g.force_limit_n:g} N limit"
                       if np.isfinite(contact_force_n) else f"non-finite contact force {contact_force_n}")
        stale = leader_q is None or leader_age_s > g.leader_timeout_s
        if self.aborted:
            start, q, up, hand_z = self._retreat
            clear = (now_s - start >= g.retreat_s and np.isfinite(contact_force_n)
                     and contact_force_n <= g.force_ceiling_n)
            if (clear and not stale and self.pad_height_m is not None
                    and self.pad_height_m(leader_q) >= hand_z + g.reengage_height_m):
                self.reset()  # retreated, and the hand came away: follow again, from the retreat's pose
            else:
                u = (now_s - start) / g.retreat_s
                slope = 30.0 * u * u * (1.0 - u) ** 2 / g.retreat_s if u < 1.0 else 0.0
                return follower_pd_torque(q + minimum_jerk(u) * up, slope * up, state.q, state.dq,
                                          g.kp_nm_per_rad, g.kd_nms_per_rad)
        dt_s = min(max(now_s - self._last_step_s, 0.0), 1.0) if self._last_step_s is not None else 0.0
        self._last_step_s = now_s
        self.backoff_m = force_backoff_m(self.backoff_m, contact_force_n, g.force_ceiling_n,
                                         g.force_compliance_m_per_n, g.force_time_constant_s, dt_s)
        target_q, target_dq = self.target(state, leader_q, leader_dq, stale, now_s)
        if self.backoff_m > 1e-6:
            target_q = target_q + self.backoff_m * straight_up(state.jacobian)
        return follower_pd_torque(target_q, target_dq, state.q, state.dq, g.kp_nm_per_rad, g.kd_nms_per_rad)

    def target(self, state, leader_q, leader_dq, stale: bool, now_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The joint target and its velocity: the hold's, or the leader's (plus a rejoin's closing gap)."""
        g = self.gains
        if stale:
            if not self.holding or self.hold_q is None:
                self.holds += not self.holding
                self.hold_q = np.array(state.q, dtype=float)
                self.hold_since_s = now_s
            self.holding, self.rejoin = True, None
            return self.hold_q, np.zeros(7)
        if self.holding and self.holds and now_s - self.hold_since_s >= g.rejoin_after_s:
            # back after an outage: rejoin from the hold's target, not the measured joints. In contact
            # the phantom holds the arm off that target; starting from where it is would drop the PD's
            # push at once, and the pad would jump by that deflection.
            gap = self.hold_q - np.asarray(leader_q, dtype=float)
            # A minimum-jerk move's peak speed is 1.875 × its mean speed.
            duration = max(g.rejoin_s, 1.875 * float(np.abs(gap).max()) / g.rejoin_speed_rad_per_s)
            self.rejoin = (now_s, duration, gap)
        self.holding = False
        if self.rejoin is not None:
            start, duration, gap = self.rejoin
            u = (now_s - start) / duration
            if u >= 1.0:
                self.rejoin = None
            else:
                left = 1.0 - minimum_jerk(u)
                slope = 30.0 * u * u * (1.0 - u) ** 2 / duration  # d(minimum_jerk)/dt
                return leader_q + left * gap, leader_dq - slope * gap
        return leader_q, leader_dq

    def abort(self, state, leader_q: np.ndarray | None, now_s: float, reason: str) -> None:
        """Stop following: retreat ``retreat_height_m`` straight up from where the arm is, then hold."""
        up = self.gains.retreat_height_m * straight_up(state.jacobian)
        self.aborts += 1
        self.abort_reason, self.rejoin, self.backoff_m = reason, None, 0.0
        # Re-engaging is measured from where the hand was when it tripped (the follower may be pressed
        # deeper than the leader, whom the wall holds at the surface); without a leader, from the pad.
        hand_z = (self.pad_height_m(leader_q) if self.pad_height_m is not None and leader_q is not None
                  else float(state.position[2]))
        self._retreat = (now_s, np.array(state.q, dtype=float), up, hand_z)


def straight_up(jacobian: np.ndarray) -> np.ndarray:
    """The joint motion (rad per m) that moves the pad 1 m up (+z, world) without turning it: the
    least-squares solution through the 6 × 7 Jacobian's pseudo-inverse."""
    return np.linalg.pinv(jacobian) @ np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


class CartesianMode:
    """A pad target per tick → torque, with the target's slope as velocity feedforward."""

    def __init__(self, gains: CartesianGains, ready_q: np.ndarray):
        self.gains, self.ready_q = gains, ready_q
        self.hold_target: Target | None = None  # the pose held while there is nothing to follow
        self.previous: Target | None = None

    def reset(self) -> None:
        self.hold_target = self.previous = None

    def held(self, state) -> Target:
        self.hold_target = self.hold_target or Target(state.position, state.rotation)
        return self.hold_target

    def track(self, state, target: Target, dt_s: float, velocity_m_per_s=None) -> np.ndarray:
        """Torque toward ``target``; its velocity is the slope since the last tick unless given."""
        if velocity_m_per_s is None:
            velocity, angular_velocity = feedforward_velocity(self.previous, target, dt_s)
        else:
            velocity, angular_velocity = velocity_m_per_s, np.zeros(3)
        self.previous = target
        return cartesian_tracking_torque(state, target.position_m, velocity, target.rotation, angular_velocity,
                                         self.ready_q, self.gains)


class ReplayMode(CartesianMode):
    """Executes the last path given to ``start``; holds the pad's pose without one."""

    def __init__(self, config: ReplayConfig, ready_q: np.ndarray):
        super().__init__(config.gains, ready_q)
        self.config = config
        self.replay: PathReplay | None = None

    def start(self, path: TimedPath, position_m: np.ndarray, rotation: np.ndarray, now_s: float,
              requested_start_s: float | None = None) -> PathReplay:
        """A new path replaces the current one; it starts from the pad's pose (``position_m``,
        ``rotation``) at ``now_s``, with the current ``config`` (a run-time change applies from the
        next path)."""
        self.gains = self.config.gains
        self.replay = PathReplay(path, self.config, position_m, rotation, now_s, requested_start_s)
        return self.replay

    def stop(self) -> None:
        self.replay = None
        self.reset()

    def step(self, state, contact_force_n: float, now_s: float, dt_s: float) -> np.ndarray:
        if self.replay is None:
            return self.track(state, self.held(state), dt_s)
        return self.track(state, self.replay.target(now_s, contact_force_n, dt_s), dt_s)


class TrackMode(CartesianMode):
    """Follows the delayed command of ``tracker`` (a ``heart.track.Tracker``) at the orientation ``rotation``; ``following`` is False
    while no command has come through the delay line yet (the pad holds where it is)."""

    def __init__(self, tracker, gains: CartesianGains, rotation: np.ndarray, ready_q: np.ndarray):
        super().__init__(gains, ready_q)
        self.tracker, self.rotation = tracker, rotation
        self.following = False

    def step(self, state, tick_s: float, now_s: float, dt_s: float) -> np.ndarray:
        command = self.tracker.command(tick_s, now_s)
        self.following = command is not None
        if command is None:
            return self.track(state, Target(self.held(state).position_m, self.rotation), dt_s, np.zeros(3))
        position, velocity = command
        return self.track(state, Target(position, self.rotation), dt_s, velocity)


PATH_FRAMES = (WORLD_FRAME, PHANTOM_FRAME)


def requested_path(frame_id: str, positions_m: np.ndarray, quaternions_xyzw: np.ndarray, stamps_s: np.ndarray,
                   start_stamp_s: float, now_s: float, config: ReplayConfig, phantom: Phantom,
                   pad_rotation: np.ndarray) -> TimedPath:
    """A path request (the poses of a nav_msgs/Path) as a world-frame TimedPath, or a ValueError that
    says why it must not be executed: an unknown frame, bad poses, or a start stamp older than
    ``replay_max_path_age_s`` (the topic is latched: an old plan, not a request). All-zero quaternions
    keep the pad's current orientation ``pad_rotation``; ``now_s`` is the stamps' clock."""
    if frame_id not in PATH_FRAMES:
        raise ValueError(f"frame '{frame_id}' is not one of {', '.join(PATH_FRAMES)}")
    age_s = now_s - start_stamp_s
    if start_stamp_s > 0 and age_s > config.replay_max_path_age_s:
        raise ValueError(f"it was stamped {age_s:.1f} s ago (replay_max_path_age_s "
                         f"{config.replay_max_path_age_s:g} s): an old plan, not a request")
    to_world = phantom.rotation if frame_id == PHANTOM_FRAME else np.eye(3)
    keep, pressing = to_world.T @ pad_rotation, None
    if config.replay_follow_surface:
        keep, pressing = surface_following(phantom, positions_m, keep, frame_id)
    path = TimedPath.from_poses(positions_m, quaternions_xyzw, stamps_s, config.replay_path_period_s,
                                keep_rotation=keep, pressing=pressing)
    return path.transformed(phantom.rotation, phantom.position_m) if frame_id == PHANTOM_FRAME else path


def surface_following(phantom: Phantom, positions_m: np.ndarray, pad_rotation: np.ndarray, frame_id: str
                      ) -> tuple[np.ndarray, np.ndarray]:
    """For path poses (N, 3) in ``frame_id``: the pad orientation pressing along the local surface
    normal under each (its x axis kept as near ``pad_rotation``'s as the tangent plane allows; same
    frame as ``pad_rotation``), and whether each pose lies below the surface (presses into it)."""
    positions_m = np.asarray(positions_m, float).reshape(-1, 3)
    local = positions_m if frame_id == PHANTOM_FRAME else phantom.to_phantom(positions_m)
    fields = phantom.sample_fields(local[:, :2])
    to_frame = np.eye(3) if frame_id == PHANTOM_FRAME else phantom.rotation
    x_hint = to_frame.T @ np.asarray(pad_rotation)[:, 0]  # in the phantom frame
    rotations = np.array([to_frame @ approach_frame(normal, x_hint) for normal in fields[1:4].T])
    return rotations, local[:, 2] < fields[0]
