"""A person at a terminal as the hand on the leader: keys move the hand target, space presses.

A terminal sends key presses, never releases. A held key is recognised by its auto-repeat: the same
key again within ``key_repeat_s``. A tap moves the target one step; a held key moves it at a speed
(both per ``KeyboardConfig``, coarse or fine) until its repeats stop. Space starts and ends a press
with ``press_force_n`` (the hand then pushes down instead of holding its height); ``+``/``-`` change
that force. While pressing, keys must keep coming (a held key repeats): after ``press_timeout_s``
without one the press is released, as a hand lets go. The target stays inside a ``Workspace`` box
around the phantom: a move that would leave it is refused and said, never clamped silently.

Keys (``KEYS``): w/s ±x, a/d ±y, r/f up/down, c coarse/fine, space press on/off, +/- press force,
h home, p pause/resume the recording, q quit. The wrench is the scripted demonstrator's hand's
(``teleoperators/demonstrator.HandImpedance`` and ``hand_wrench``).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from palpation_ros.config import check_positive, from_params, param
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.teleoperators.demonstrator import PRESS_RAMP_S, HandTarget

MOVES = {"w": (1, 0, 0), "s": (-1, 0, 0), "a": (0, 1, 0), "d": (0, -1, 0), "r": (0, 0, 1), "f": (0, 0, -1)}
MOVE_NAMES = {"w": "+x", "s": "-x", "a": "+y", "d": "-y", "r": "up", "f": "down"}
KEYS = ("w/s ±x  a/d ±y  r/f up/down  (tap: a step, hold: move)  c coarse/fine  space press on/off  "
        "+/- press force  h home  p pause/resume recording  q quit")
QUIT, PAUSE = "quit", "pause"  # what ``handle`` asks of its caller
EDGE_TOLERANCE_M = 1e-9  # steps that add up to the box's edge reach it, rounding notwithstanding


@dataclasses.dataclass(frozen=True)
class KeyboardConfig:
    """The ``keyboard_operator`` section of a params file (m, s, N)."""

    coarse_step_m: float = param(0.005, "a tap's step, coarse (m)")
    fine_step_m: float = param(0.001, "a tap's step, fine (m)")
    coarse_speed_m_per_s: float = param(0.02, "a held key's speed, coarse (m/s)")
    fine_speed_m_per_s: float = param(0.004, "a held key's speed, fine (m/s)")
    # The same key again within this long is its auto-repeat (a held key): terminals repeat at 25-33 Hz.
    key_repeat_s: float = param(0.12, "the same key again within this long is a held key's auto-repeat (s)")
    press_force_n: float = param(3.0, "the press force at start (N)")
    press_force_step_n: float = param(0.5, "+/- change the press force by this (N)")
    # The follower's replay force ceiling.
    press_force_max_n: float = param(8.0, "the press force never exceeds this (N)")
    press_timeout_s: float = param(1.0, "no key for this long while pressing releases the press (s)")
    # The workspace box, phantom frame: the footprint plus a margin, from below the top surface to above it.
    workspace_margin_m: float = param(0.01, "the workspace box: the phantom's footprint plus this (m)")
    workspace_below_surface_m: float = param(0.005, "the workspace box's floor: this far below the phantom's top "
                                                    "surface (m)")
    workspace_above_surface_m: float = param(0.06, "the workspace box's ceiling: this far above the phantom's top "
                                                   "surface (m)")

    def __post_init__(self):
        check_positive("KeyboardConfig", **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
        if not self.press_force_n <= self.press_force_max_n:
            raise ValueError(f"KeyboardConfig: press_force_n ({self.press_force_n} N) must not exceed "
                             f"press_force_max_n ({self.press_force_max_n} N)")

    @classmethod
    def from_params(cls, params: dict) -> "KeyboardConfig":
        return from_params(cls, params, "keyboard_operator parameters")


class Workspace:
    """The box the hand target must stay in: the phantom's footprint plus ``margin_m`` in x and y, from
    ``below_m`` under its top surface to ``above_m`` over it (phantom frame)."""

    def __init__(self, phantom: Phantom, margin_m: float, below_m: float, above_m: float):
        self.phantom = phantom
        half = np.asarray(phantom.size_m, float) / 2 + margin_m
        top = phantom.top_z_m - phantom.position_m[2]
        self.low = np.array([-half[0], -half[1], top - below_m])
        self.high = np.array([half[0], half[1], top + above_m])

    def refusal(self, position_world: np.ndarray) -> str | None:
        """Why ``position_world`` is outside the box (which edge, in mm), or None inside it."""
        local = self.phantom.to_phantom(np.asarray(position_world, float)[None])[0]
        for axis, name in enumerate("xyz"):
            if local[axis] < self.low[axis] - EDGE_TOLERANCE_M:
                return f"{name} would pass the workspace edge {1e3 * self.low[axis]:+.0f} mm"
            if local[axis] > self.high[axis] + EDGE_TOLERANCE_M:
                return f"{name} would pass the workspace edge {1e3 * self.high[axis]:+.0f} mm"
        return None


class KeyboardHand:
    """The hand target from key events; ``handle`` each key with its time, ``update`` before reading it."""

    def __init__(self, config: KeyboardConfig, workspace: Workspace, start_position: np.ndarray,
                 rotation: np.ndarray):
        self.config, self.workspace = config, workspace
        self.start = np.array(start_position, dtype=float)
        if workspace.refusal(self.start) is not None:
            raise ValueError(f"the start pose is outside the workspace box: {workspace.refusal(self.start)}")
        self.position = self.start.copy()
        self.rotation = rotation
        self.fine = False
        self.pressing = False
        self.press = 0.0                 # the press weight, ramped toward 0 or 1
        self.press_force_n = config.press_force_n
        self.message = "ready"           # what the last key did, or why it was refused
        self.last_key = ""
        self.last_key_s = -np.inf
        self.held_key = ""               # the key whose auto-repeat is moving the target
        self.updated_s: float | None = None

    @property
    def step_m(self) -> float:
        return self.config.fine_step_m if self.fine else self.config.coarse_step_m

    @property
    def speed_m_per_s(self) -> float:
        return self.config.fine_speed_m_per_s if self.fine else self.config.coarse_speed_m_per_s

    def handle(self, key: str, now_s: float) -> str | None:
        """Apply one key pressed at ``now_s`` (s, monotonic); QUIT or PAUSE for the caller to act on."""
        self.update(now_s)
        repeat = key == self.last_key and now_s - self.last_key_s < self.config.key_repeat_s
        self.last_key, self.last_key_s = key, now_s
        if key in MOVES:
            if repeat:
                self.held_key = key      # moves in update() while its repeats keep coming
            else:
                self.held_key = ""
                self._move(np.array(MOVES[key], float) * self.step_m,
                           f"{MOVE_NAMES[key]} {1e3 * self.step_m:g} mm")
            return None
        self.held_key = ""
        if repeat:
            return None                  # a held space, h, p...: once is what it means
        if key == " ":
            self.pressing = not self.pressing
            self.message = f"press {self.press_force_n:.1f} N" if self.pressing else "press released"
        elif key in "+=-":
            change = self.config.press_force_step_n * (1 if key in "+=" else -1)
            wanted = round(self.press_force_n + change, 6)
            if not 0 < wanted <= self.config.press_force_max_n:
                self.message = (f"refused: press force stays within 0-{self.config.press_force_max_n:g} N "
                                f"(the follower's force ceiling)")
            else:
                self.press_force_n = wanted
                self.message = f"press force {wanted:.1f} N"
        elif key == "c":
            self.fine = not self.fine
            self.message = (f"{'fine' if self.fine else 'coarse'}: step {1e3 * self.step_m:g} mm, "
                            f"hold {1e3 * self.speed_m_per_s:g} mm/s")
        elif key == "h":
            self.position, self.pressing = self.start.copy(), False
            self.message = "home"
        elif key == "p":
            return PAUSE
        elif key in ("q", "\x03"):
            return QUIT
        else:
            self.message = f"key {key!r} means nothing here"
        return None

    def _move(self, delta_m: np.ndarray, what: str) -> bool:
        wanted = self.position + delta_m
        refusal = self.workspace.refusal(wanted)
        if refusal is not None:
            self.message = f"refused {what}: {refusal}"
            self.held_key = ""
            return False
        self.position = wanted
        self.message = f"moved {what}"
        return True

    def update(self, now_s: float) -> None:
        """Advance to ``now_s``: a held key's motion, the press ramp and the press's dead-man timeout."""
        dt = 0.0 if self.updated_s is None else max(0.0, now_s - self.updated_s)
        self.updated_s = now_s
        if self.held_key:
            # The motion runs until one repeat interval after the last repeat.
            moving_s = min(dt, max(0.0, self.last_key_s + self.config.key_repeat_s - (now_s - dt)))
            if moving_s > 0:
                key = self.held_key
                self._move(np.array(MOVES[key], float) * self.speed_m_per_s * moving_s,
                           f"{MOVE_NAMES[key]} (held, {1e3 * self.speed_m_per_s:g} mm/s)")
            if now_s - self.last_key_s >= self.config.key_repeat_s:
                self.held_key = ""
        if self.pressing and now_s - self.last_key_s > self.config.press_timeout_s:
            self.pressing = False
            self.message = f"no key for {self.config.press_timeout_s:g} s: press released"
        ramp = dt / PRESS_RAMP_S
        self.press = min(1.0, self.press + ramp) if self.pressing else max(0.0, self.press - ramp)

    def target(self) -> HandTarget:
        phase = "pressing" if self.pressing else ("releasing" if self.press > 0 else "keyboard")
        return HandTarget(self.position.copy(), self.rotation, self.press, self.press_force_n, phase)
