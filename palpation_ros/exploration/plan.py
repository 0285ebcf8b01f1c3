"""One point palpation of a site as a timed pad path (world frame): what the in-process rig tracks and
what the ``explorer`` node publishes on /path/generated for the follower's ``replay`` mode.

The path, with times from 0 (s):

- ``0``: ``approach_height_m`` above the (jittered) site along its surface normal, the pad facing the
  surface with the action's start tilt (pose 0: the follower's replay approaches it from wherever the
  pad is; the rig places the arm there);
- ``0 → approach_s``: minimum-jerk descent to the start pose, ``press`` into the surface along the normal;
- ``settle_s``: hold the start pose;
- ``duration_s``: the action's sinusoids (``actions.trajectory``) about the start pose; the skin is
  sampled at ``sample_times_s`` = ``time_samples`` instants evenly over it;
- ``retreat_s``: minimum-jerk lift to ``retreat_height_m`` above the surface.

Placement repeatability: the site is offset by N(0, site_jitter_m) in x and y and the start depth by
N(0, depth_jitter_m) (how well the surface is registered), drawn from the palpation's own generator,
so a palpation's path is the same in process and in the graph.

On a curved phantom the start pose faces the surface, as a clinician's fingers do: the pad's axes are
the downward ones turned by the smallest rotation that takes world z onto the site's normal, and the
action's tilts and depth are about and along those axes. (Pressing straight down on the dome's 27°
slopes loaded one edge of the pad, a different edge at each site, and the first principal component
learned the site, not the lump.) On a flat phantom the normal is z and nothing turns.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from palpation_ros.control.path_tracking import TimedPath, minimum_jerk
from palpation_ros.exploration.actions import ExplorerConfig, trajectory
from palpation_ros.phantoms.phantom import Phantom, Site


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


@dataclasses.dataclass(frozen=True)
class PalpationPlan:
    surface_m: np.ndarray    # world point of the surface over the jittered site
    press_m: float           # start depth below the surface, along the normal (m)
    params: np.ndarray       # the action (A_rx, A_ry, A_z, ω_rx, ω_ry, ω_z)
    down: np.ndarray         # pad orientation facing the surface (world)
    config: ExplorerConfig
    normal: np.ndarray       # outward surface normal at the site (world)

    @property
    def action_start_s(self) -> float:
        return self.config.approach_s + self.config.settle_s

    @property
    def action_end_s(self) -> float:
        return self.action_start_s + self.config.duration_s

    @property
    def end_s(self) -> float:
        return self.action_end_s + self.config.retreat_s

    @property
    def sample_times_s(self) -> np.ndarray:
        """The ``time_samples`` instants (s, path time) the skin is read at, evenly over the action."""
        return self.action_start_s + np.linspace(0.0, self.config.duration_s, self.config.time_samples)

    def _action_pose(self, t_action: float):
        rx, ry, dz = trajectory(self.params, t_action)[0]
        return self.surface_m - (self.press_m + dz) * self.normal, self.down @ _rot_x(rx) @ _rot_y(ry)

    def pose(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(position m, rotation) of the pad at path time ``t_s`` (clamped to [0, end])."""
        cfg = self.config
        start, start_rotation = self._action_pose(0.0)
        if t_s < self.action_start_s:
            above = self.surface_m + cfg.approach_height_m * self.normal
            return above + minimum_jerk(max(t_s, 0.0) / cfg.approach_s) * (start - above), start_rotation
        if t_s <= self.action_end_s:
            return self._action_pose(t_s - self.action_start_s)
        last, last_rotation = self._action_pose(cfg.duration_s)
        lifted = self.surface_m + cfg.retreat_height_m * self.normal
        return last + minimum_jerk((t_s - self.action_end_s) / cfg.retreat_s) * (lifted - last), last_rotation

    def timed_path(self, period_s: float) -> TimedPath:
        """The plan sampled every ``period_s`` up to (at least) its end, for the follower's replay."""
        if period_s <= 0:
            raise ValueError(f"PalpationPlan.timed_path: period_s must be > 0, got {period_s}")
        times = np.arange(int(np.ceil(self.end_s / period_s - 1e-9)) + 1) * period_s
        poses = [self.pose(t) for t in times]
        return TimedPath(times, np.array([p for p, _ in poses]), np.array([r for _, r in poses]))


def plan_palpation(phantom: Phantom, site: Site, params, config: ExplorerConfig, down: np.ndarray,
                   rng: np.random.Generator) -> PalpationPlan:
    """The path of one palpation of ``site`` with action ``params``, its placement jitter drawn from ``rng``."""
    jitter = rng.normal(0.0, config.site_jitter_m, 2)
    press = config.press_depth_m + rng.normal(0.0, config.depth_jitter_m)
    xy = phantom.to_world(np.r_[site.xy_m, 0.0])[:2] + jitter
    height = phantom.surface_height_world(xy)[0]
    if not np.isfinite(height):
        raise ValueError(f"site {site.label} at {site.xy_m.tolist()} m (jittered) is off phantom '{phantom.name}'")
    normal = phantom.surface_normal_world(xy)[0]
    facing = _turn_z_onto(normal) @ np.asarray(down, float)
    return PalpationPlan(np.r_[xy, height], float(press), np.asarray(params, float), facing, config, normal)


def _turn_z_onto(normal: np.ndarray) -> np.ndarray:
    """The smallest rotation taking world z onto the unit vector ``normal``: about z × normal."""
    axis = np.cross([0.0, 0.0, 1.0], normal)
    sin = np.linalg.norm(axis)
    if sin < 1e-12:
        return np.eye(3)
    return pin.exp3(axis / sin * np.arctan2(sin, normal[2]))


def palpation_rng(seed: int, action: int, class_index: int, sample: int) -> np.random.Generator:
    """The placement generator of one palpation (seed, action, class, sample): the same whatever runs it."""
    return np.random.default_rng([seed, action, class_index, sample, 2])


def skin_rng(seed: int, action: int, class_index: int, sample: int) -> np.random.Generator:
    """The in-process skin's noise generator of one palpation, independent of its placement."""
    return np.random.default_rng([seed, action, class_index, sample + 10_000, 2])
