"""The ``examiner`` section of ``config/examination.yaml`` (each value's reason is there)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from palpation_ros.config import check_positive, config_dir, from_params, load_section, param
from palpation_ros.examination.config import PARAMS_FILE
from palpation_ros.examiner.palpations import Motion

SECTION = "examiner"


@dataclasses.dataclass(frozen=True)
class ExaminerConfig:
    """The ``examiner`` section of ``config/examination.yaml`` (each value's reason is there)."""

    surface_resolution_m: float = param(0.001, "lattice of the surface's height and normal fits (m)")
    surface_fit_radius_m: float = param(0.004, "each lattice node's plane is fitted through the cloud points this "
                                               "near (m)")
    surface_min_points: int = param(6, "fewer cloud points in reach: off the cloud")
    surface_max_gap_m: float = param(0.003, "no cloud point this near: off the cloud (m)")
    surface_edge_band_m: float = param(0.001, "this much of the cloud's rim is off it too (m)")
    surface_raised_m: float = param(0.0003, "the top: raised this above the flat base around it (m)")
    lift_m: float = param(0.004, "a touch starts and ends this far over the surface, along its normal (m)")
    travel_clearance_m: float = param(0.008, "between touches the pad travels this high over the highest surface "
                                             "near its way (m)")
    travel_corridor_m: float = param(0.02, "... within this of the way (m): the arm's lag takes it off the line")
    travel_speed_m_s: float = param(0.05, "travel speed between touches (m/s)")
    descend_speed_m_s: float = param(0.01, "speed down along the normal to a touch (m/s)")
    dwell_s: float = param(0.2, "wait over a touch before going down (s)")
    slide_speed_m_s: float = param(0.03, "a slide's speed (m/s)")
    press_hold_s: float = param(0.6, "a press is held this long (s)")
    path_period_s: float = param(0.05, "pose spacing of the paths (s)")
    initial_strain: float = param(0.1, "indentation / thickness at the target force before a press measured it")
    settle_s: float = param(0.05, "simulated after each path before the next is planned (s)")
    p_low: float = param(0.05, "a cell is classified when P(inclusion) is below this ...")
    p_high: float = param(0.95, "... or above this")
    resolved_std: float = param(0.05, "... or its posterior standard deviation is down to this")
    straddle_beta: float = param(1.96, "the straddle acquisition: beta * std - |mean - log(inclusion_contrast)|")
    candidate_step_m: float = param(0.002, "lattice of the press centres considered (m)")
    pad_overhang_m: float = param(0.006, "slides and presses may carry the pad this far over the top's edge (m)")
    presses_per_round: int = param(2, "presses chosen per map update")
    max_presses: int = param(12, "at most this many presses after the coarse pass")
    time_budget_s: float = param(80.0, "simulated time after which no new round starts (s)")
    learned_model: str = param("models/path_tcn.pt", "the learned strategy's path model file")
    learned_demo_phantom: str = param("silicone_block", "the learned strategy: phantom of the demonstration its first "
                                                        "window comes from")
    learned_demo_seed: int = param(100, "the learned strategy: seed of that demonstration")
    learned_demo_s: float = param(16.0, "the learned strategy: length of that demonstration (s)")

    def __post_init__(self):
        check_positive("ExaminerConfig", **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                                            if f.name not in ("learned_model", "learned_demo_phantom",
                                                              "learned_demo_seed")})
        if not 0.0 < self.p_low < 0.5 < self.p_high < 1.0:
            raise ValueError(f"ExaminerConfig: need 0 < p_low < 0.5 < p_high < 1, got p_low={self.p_low}, "
                             f"p_high={self.p_high}")
        for name in ("surface_min_points", "presses_per_round", "max_presses"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"ExaminerConfig: {name} must be an integer, got {getattr(self, name)!r}")

    @classmethod
    def from_params(cls, params: dict) -> "ExaminerConfig":
        return from_params(cls, params, f"{SECTION} parameters")

    @classmethod
    def load(cls, params_file: str | Path | None = None, **overrides) -> "ExaminerConfig":
        return load_section(cls, params_file or config_dir() / PARAMS_FILE, SECTION, overrides)

    @property
    def motion(self) -> Motion:
        return Motion(self.lift_m, self.travel_clearance_m, self.travel_corridor_m, self.travel_speed_m_s, self.descend_speed_m_s, self.slide_speed_m_s,
                      self.press_hold_s, self.path_period_s, self.dwell_s)

