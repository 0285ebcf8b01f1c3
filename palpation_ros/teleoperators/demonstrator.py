"""A scripted stand-in for the human expert: a hand that pushes the leader's pad, never the follower.

The hand is an impedance toward a moving target (the operator's intention), plus, while palpating, a
downward press force in place of the vertical spring (a person controls how hard they press, not
where the finger ends up). The ``palpation`` program follows seed 000 Fig. 1c in the phantom frame:
a contact stroke along +y, a lift, a no-contact return along −y, a shift along +x, and again until
the surface is covered. Press force, speed, stroke length, spacing and lift vary from stroke to
stroke, and the demonstration's overall style (slower or faster, firmer or lighter) from seed to
seed. ``free_space`` wanders in the air above the phantom (for tracking tests); ``press`` pushes
down on the phantom's centre with the top of the press-force range and holds (for the wall).
"""
from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from palpation_ros.config import check_positive, from_params, param
from palpation_ros.control.path_tracking import minimum_jerk
from palpation_ros.geometry import approach_frame, as_finite
from palpation_ros.phantoms.phantom import Phantom

PROGRAMS = ("palpation", "free_space", "press")
STROKE_PIECES = 4  # a stroke's pieces, each with its own small sideways wander
PRESS_RAMP_S = 1.0  # how long the hand takes to shift from holding a height to pressing (s)
LAST_LINE_GAP_M = 0.004  # a line closer than this to the +x edge line is the last one


@dataclasses.dataclass(frozen=True)
class HandImpedance:
    """The operator's hand as an impedance on the leader's pad (the ``/**`` section of a params file:
    the scripted demonstrator's hand and the keyboard operator's are the same hand)."""

    hand_stiffness_n_per_m: float = param(400.0, "the hand's impedance toward its target (N/m)")
    hand_damping_ns_per_m: float = param(40.0, "the hand's damping (N·s/m)")
    hand_rotational_stiffness_nm_per_rad: float = param(4.0, "the hand's rotational stiffness (N·m/rad)")
    hand_rotational_damping_nms_per_rad: float = param(0.3, "the hand's rotational damping (N·m·s/rad)")

    def __post_init__(self):
        check_positive("HandImpedance", **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)})

    @classmethod
    def from_params(cls, params: dict) -> "HandImpedance":
        return from_params(cls, params, "hand parameters")


@dataclasses.dataclass(frozen=True)
class DemonstratorConfig:
    """The ``demonstrator`` section of a params file; (low, high) pairs are drawn per stroke."""

    program: str = param("palpation", "palpation (seed 000 strokes), free_space (wander in the air) or press "
                                      "(push the centre)")
    seed: int = param(0, "seed of the strokes' variation")
    press_force_n: tuple = param((2.5, 5.0), "press force range drawn per stroke (N)")
    contact_speed_m_per_s: tuple = param((0.010, 0.013), "stroke speed range (m/s)")
    return_speed_m_per_s: tuple = param((0.05, 0.07), "speed range of the moves above the surface, to and back from a "
                                                      "stroke (m/s)")
    stroke_margin_m: tuple = param((0.001, 0.004), "range of the distance kept from the phantom's edges, drawn per "
                                                   "stroke (m)")
    stroke_spacing_m: tuple = param((0.013, 0.017), "range of the shift along x between strokes (m)")
    lift_height_m: tuple = param((0.015, 0.03), "range of the height above the surface the pad returns at (m)")

    def __post_init__(self):
        if self.program not in PROGRAMS:
            raise ValueError(f"DemonstratorConfig: unknown program '{self.program}'; choose one of {PROGRAMS}")
        for name in ("press_force_n", "contact_speed_m_per_s", "return_speed_m_per_s", "stroke_margin_m",
                     "stroke_spacing_m", "lift_height_m"):
            low, high = getattr(self, name)
            if not 0 < low <= high:
                raise ValueError(f"DemonstratorConfig: {name} must be a range 0 < low <= high, got {[low, high]}")

    @classmethod
    def from_params(cls, params: dict) -> "DemonstratorConfig":
        return from_params(cls, params, "demonstrator parameters")


@dataclasses.dataclass(frozen=True)
class Segment:
    """The hand target moves from ``start`` to ``end`` (world, m) over [t0, t1] with minimum jerk,
    turning from ``rotation_start`` to ``rotation_end``; ``press`` is the weight of the press force
    (0 in the air, 1 pressing)."""

    t0: float
    t1: float
    start: np.ndarray
    end: np.ndarray
    rotation_start: np.ndarray
    rotation_end: np.ndarray
    press_start: float
    press_end: float
    press_force_n: float
    phase: str

    @functools.cached_property
    def turn(self) -> np.ndarray:
        """The rotation vector (rad, start frame) from rotation_start to rotation_end."""
        return pin.log3(self.rotation_start.T @ self.rotation_end)


class HandTarget(NamedTuple):
    """Where the hand wants the pad at one instant (world frame)."""

    position: np.ndarray
    rotation: np.ndarray
    press: float          # 0: hold the height, 1: press with press_force_n
    press_force_n: float
    phase: str


class _Plan:
    """Builds a demonstrator's segments one move at a time, each starting where the last ended."""

    def __init__(self, demonstrator: "Demonstrator"):
        self.demonstrator = demonstrator
        self.segments: list[Segment] = []
        self.t = 0.0
        self.here = demonstrator.start_position
        self.rotation = demonstrator.start_rotation

    def move(self, target, duration_s: float, press_end: float, force_n: float, phase: str) -> None:
        target = np.asarray(target, float)
        rotation = self.demonstrator._approach_rotation(target)
        press_start = self.segments[-1].press_end if self.segments else 0.0
        self.segments.append(Segment(self.t, self.t + duration_s, self.here, target, self.rotation, rotation,
                                     press_start, press_end, force_n, phase))
        self.t, self.here, self.rotation = self.t + duration_s, target, rotation


class Demonstrator:
    """Plans a demonstration from its seed and gives the hand's wrench on the leader pad at time t."""

    def __init__(self, config: DemonstratorConfig, phantom: Phantom, start_position: np.ndarray,
                 pad_size_m: tuple = (0.0188, 0.0282), hand: HandImpedance = HandImpedance()):
        self.config, self.hand = config, hand
        self.phantom = phantom
        self.pad_half_m = np.asarray(pad_size_m, float) / 2   # keeps the whole pad on the phantom
        self.rng = np.random.default_rng(config.seed)
        self.start_position = as_finite("start_position", start_position, (3,))
        self.start_rotation = self._approach_rotation(self.start_position)
        planners = {"palpation": self._plan_palpation, "press": self._plan_press}
        self.segments = planners[config.program]() if config.program in planners else []
        # free_space: a Lissajous wander (amplitudes m, rates rad/s, phases rad) drawn from the seed.
        self.wander = (self.rng.uniform(0.03, 0.05, 3) * np.array([1.0, 1.6, 0.6]),
                       self.rng.uniform(0.6, 1.2, 3), self.rng.uniform(0, 2 * np.pi, 3))
        self.duration_s = self.segments[-1].t1 if self.segments else float("inf")
        self._index = 0

    # -- planning -------------------------------------------------------------------------------
    def _draw(self, name: str, style: float = 1.0) -> float:
        low, high = getattr(self.config, name)
        return float(np.clip(self.rng.uniform(low, high) * style, low * 0.8, high * 1.2))

    def _approach_rotation(self, position: np.ndarray) -> np.ndarray:
        """The pad pressing along the surface normal under ``position`` (straight down off the phantom)."""
        return approach_frame(self.phantom.surface_normal_world(position[:2])[0])

    def _surface_point(self, x: float, y: float, above_m: float = 0.0) -> np.ndarray:
        local = np.array([[x, y, 0.0]])
        local[0, 2] = self.phantom.sample_fields(local[:, :2])[0, 0] + above_m
        return self.phantom.to_world(local)[0]

    def _plan_palpation(self) -> list[Segment]:
        # A demonstration-wide style on top of the per-stroke variation: some operators are slower,
        # some press harder.
        speed_style = self.rng.uniform(0.9, 1.1)
        press_style = self.rng.uniform(0.85, 1.15)
        half = self.phantom.size_m / 2
        pad_half = self.pad_half_m
        plan = _Plan(self)
        # Lines along y from the −x edge, one spacing apart, and a last one at the +x edge, so the pad
        # passes over the whole face (an examination covers it, seed 000 Fig. 1c).
        x_last = half[0] - pad_half[0] - self._draw("stroke_margin_m") * 0.5
        lines = [-half[0] + pad_half[0] + self._draw("stroke_margin_m") * 0.5]
        while lines[-1] + LAST_LINE_GAP_M < x_last:
            lines.append(min(lines[-1] + self._draw("stroke_spacing_m"), x_last))
        for x in lines:
            margin = self._draw("stroke_margin_m")
            y0, y1 = -half[1] + pad_half[1] + margin, half[1] - pad_half[1] - self._draw("stroke_margin_m")
            lift = self._draw("lift_height_m")
            force = self._draw("press_force_n", press_style)
            contact_speed = self._draw("contact_speed_m_per_s", speed_style)
            return_speed = self._draw("return_speed_m_per_s", speed_style)
            above = self._surface_point(x, y0, lift)
            plan.move(above, max(np.linalg.norm(above - plan.here) / return_speed, 0.8), 0.0, force, "approach")
            plan.move(self._surface_point(x, y0), 1.0 + self.rng.uniform(0.0, 0.6), 0.0, force, "descend")
            plan.move(self._surface_point(x, y0), PRESS_RAMP_S + self.rng.uniform(0.1, 0.5), 1.0, force, "press")
            # The stroke in a few pieces, each with its own small sideways wander, as a hand does.
            for k in range(1, STROKE_PIECES + 1):
                yk = y0 + (y1 - y0) * k / STROKE_PIECES
                wander = self.rng.normal(0.0, 0.001)
                plan.move(self._surface_point(x + wander, yk), (y1 - y0) / STROKE_PIECES / contact_speed, 1.0,
                          force, "stroke")
            plan.move(self._surface_point(x, y1), PRESS_RAMP_S, 0.0, force, "release")
            plan.move(self._surface_point(x, y1, lift), 0.8 + self.rng.uniform(0.0, 0.4), 0.0, force, "lift")
            plan.move(self._surface_point(x, y0, lift), (y1 - y0) / return_speed, 0.0, force, "return")
        plan.move(self.start_position, 2.0, 0.0, 0.0, "retreat")
        return plan.segments

    def _plan_press(self) -> list[Segment]:
        """Press the phantom's centre with the strongest press force for 3 s, then lift off."""
        force = self.config.press_force_n[1]
        plan = _Plan(self)
        plan.move(self._surface_point(0.0, 0.0, 0.02), 1.5, 0.0, force, "approach")
        plan.move(self._surface_point(0.0, 0.0), 1.0, 0.0, force, "descend")
        plan.move(self._surface_point(0.0, 0.0), PRESS_RAMP_S, 1.0, force, "press")
        plan.move(self._surface_point(0.0, 0.0), 3.0, 1.0, force, "hold")
        plan.move(self._surface_point(0.0, 0.0, 0.02), 1.0, 0.0, force, "lift")
        return plan.segments

    # -- the hand ---------------------------------------------------------------------------------
    def segment_at(self, t: float) -> Segment:
        while self._index + 1 < len(self.segments) and t >= self.segments[self._index].t1:
            self._index += 1
        while self._index > 0 and t < self.segments[self._index].t0:
            self._index -= 1
        return self.segments[self._index]

    def target(self, t: float) -> HandTarget:
        """Where the hand wants the pad at time t (s)."""
        if self.config.program == "free_space":
            return HandTarget(self._free_space_target(t), self.start_rotation, 0.0, 0.0, "free_space")
        seg = self.segment_at(t)
        s = minimum_jerk((t - seg.t0) / max(seg.t1 - seg.t0, 1e-9))
        position = seg.start + s * (seg.end - seg.start)
        rotation = seg.rotation_start @ pin.exp3(s * seg.turn) if seg.turn.any() else seg.rotation_end
        press = seg.press_start + s * (seg.press_end - seg.press_start)
        return HandTarget(position, rotation, press, seg.press_force_n, seg.phase)

    def _free_space_target(self, t: float) -> np.ndarray:
        # Eased in from the start pose over 2 s so the hand does not jerk the leader.
        amplitude, omega, phase = self.wander
        ease = minimum_jerk(t / 2.0)
        return self.start_position + ease * amplitude * (np.sin(omega * t + phase) - np.sin(phase))

    def wrench(self, target: HandTarget, position: np.ndarray, rotation: np.ndarray,
               twist: np.ndarray) -> np.ndarray:
        """The hand's wrench on the leader pad (``hand_wrench`` with this demonstrator's hand)."""
        return hand_wrench(self.hand, target, position, rotation, twist)


def hand_wrench(impedance: HandImpedance, target: HandTarget, position: np.ndarray, rotation: np.ndarray,
                twist: np.ndarray) -> np.ndarray:
    """The hand's wrench [F; τ] (N, N·m, world axes at the pad) pulling the leader pad to ``target``.

    ``impedance``: the hand's stiffnesses and dampings; ``position``, ``rotation``, ``twist``: the leader pad's (m, rotation matrix, m/s and rad/s)."""
    cfg = impedance
    force = cfg.hand_stiffness_n_per_m * (target.position - position) - cfg.hand_damping_ns_per_m * twist[:3]
    # Pressing replaces the vertical spring with a press force; the damping stays.
    press = target.press
    force[2] = (1.0 - press) * force[2] + press * (-target.press_force_n - cfg.hand_damping_ns_per_m * twist[2])
    torque = (cfg.hand_rotational_stiffness_nm_per_rad * pin.log3(target.rotation @ rotation.T)
              - cfg.hand_rotational_damping_nms_per_rad * twist[3:])
    return np.concatenate([force, torque])
