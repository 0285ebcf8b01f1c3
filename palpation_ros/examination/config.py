"""The ``examine`` section of ``config/examination.yaml`` (see that file for what each value means)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from palpation_ros.config import check_positive, config_dir, from_params, node_params, read_params_file

PARAMS_FILE = "examination.yaml"
SECTION = "examine"


@dataclasses.dataclass(frozen=True)
class ExaminationConfig:
    pose_topic: str = "/follower/ee_pose"
    taxel_topic: str = "/tactile/forces"
    grid_resolution_m: float = 0.001
    contact_threshold_n: float = 0.02
    press_threshold_n: float = 1.0
    max_press_speed_m_s: float = 0.005
    map_smoothing_m: float = 0.0015
    background_window_m: float = 0.04
    inclusion_contrast: float = 1.3
    min_inclusion_area_m2: float = 2e-5

    def __post_init__(self):
        check_positive("ExaminationConfig", grid_resolution_m=self.grid_resolution_m,
                       contact_threshold_n=self.contact_threshold_n, press_threshold_n=self.press_threshold_n,
                       max_press_speed_m_s=self.max_press_speed_m_s,
                       map_smoothing_m=self.map_smoothing_m, background_window_m=self.background_window_m,
                       min_inclusion_area_m2=self.min_inclusion_area_m2)
        if not self.inclusion_contrast > 1.0:
            raise ValueError(f"ExaminationConfig: inclusion_contrast must be > 1 (stiffer than the surroundings), "
                             f"got {self.inclusion_contrast}")

    @classmethod
    def load(cls, params_file: str | Path | None = None, **overrides) -> "ExaminationConfig":
        params = node_params(read_params_file(params_file or config_dir() / PARAMS_FILE), SECTION)
        params.update({k: v for k, v in overrides.items() if v is not None})
        return from_params(cls, params, f"{SECTION} parameters")
