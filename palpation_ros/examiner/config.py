"""The ``examiner`` section of ``config/examination.yaml`` (each value's reason is there)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from palpation_ros.config import check_positive, config_dir, from_params, load_section
from palpation_ros.examination.config import PARAMS_FILE
from palpation_ros.examiner.palpations import Motion

SECTION = "examiner"


@dataclasses.dataclass(frozen=True)
class ExaminerConfig:
    """The ``examiner`` section of ``config/examination.yaml`` (each value's reason is there)."""

    surface_resolution_m: float = 0.001
    surface_fit_radius_m: float = 0.004
    surface_min_points: int = 6
    surface_max_gap_m: float = 0.003
    surface_edge_band_m: float = 0.001
    surface_raised_m: float = 0.0003
    lift_m: float = 0.004
    travel_speed_m_s: float = 0.05
    descend_speed_m_s: float = 0.01
    dwell_s: float = 0.2
    slide_speed_m_s: float = 0.03
    press_hold_s: float = 0.6
    path_period_s: float = 0.05
    initial_strain: float = 0.1
    settle_s: float = 0.05
    p_low: float = 0.05
    p_high: float = 0.95
    resolved_std: float = 0.05
    straddle_beta: float = 1.96
    candidate_step_m: float = 0.002
    pad_overhang_m: float = 0.006
    presses_per_round: int = 2
    max_presses: int = 12
    time_budget_s: float = 80.0
    learned_model: str = "models/path_tcn.pt"
    learned_demo_phantom: str = "silicone_block"
    learned_demo_seed: int = 100
    learned_demo_s: float = 16.0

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
        return Motion(self.lift_m, self.travel_speed_m_s, self.descend_speed_m_s, self.slide_speed_m_s,
                      self.press_hold_s, self.path_period_s, self.dwell_s)

