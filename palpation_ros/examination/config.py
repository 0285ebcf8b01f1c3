"""The ``examine`` section of ``config/examination.yaml`` (see that file for what each value means)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from palpation_ros.config import check_positive, config_dir, from_params, load_section, param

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
        return load_section(cls, params_file or config_dir() / PARAMS_FILE, SECTION, overrides)


MAP_SECTION = "stiffness_map"


@dataclasses.dataclass(frozen=True)
class StiffnessMapConfig:
    """The ``stiffness_map`` section: the Gaussian-process map of ``examination/stiffness_map.py``."""

    resolution_m: float = param(0.002, "map cell size (m)")
    tile_cells: int = param(8, "the GP is fitted per tile of this many cells a side")
    margin_cells: int = param(4, "each tile's fit sees the cells within this many of it")
    length_scale_m: float = param(0.003, "Matérn 5/2 length scale over the surface (m)")
    prior_std: float = param(0.5, "prior standard deviation of the log stiffness ratio")
    reading_noise: float = param(0.05, "one taxel reading's log-modulus noise")
    cell_noise: float = param(0.03, "per-cell error more readings do not average out")
    min_indentation_m: float = param(0.0005, "taxels pressed less than this are left out (m)")
    gain_prior_n: float = param(5.0, "a taxel's flat-field gain starts at 1, its readings' after this force (N)")
    detection_probability: float = param(0.5, "cells with P(ratio > candidate_contrast) at least this form the "
                                              "inclusion candidates")
    fit_window_m: float = param(0.015, "the size/depth fit uses the cells within this of a region's centre (m)")
    diameter_range_m: tuple[float, float] = param((0.003, 0.02), "the fit's bounds on the diameter (m)")
    max_cover_m: float = param(0.015, "the fit's bound on the cover (m)")
    inclusion_contrast: float = param(1.2, "P(inclusion) is P(stiffer than this times the background)")
    candidate_contrast: float = param(1.1, "regions likely stiffer than this times the background are candidates")
    min_explained: float = param(0.7, "a candidate is an inclusion when the fitted sphere explains this share of "
                                      "its cells' chi-square about the background")

    def __post_init__(self):
        if not self.inclusion_contrast > 1.0:
            raise ValueError(f"StiffnessMapConfig: inclusion_contrast must be > 1 (stiffer than the background), "
                             f"got {self.inclusion_contrast}")
        if not 1.0 < self.candidate_contrast <= self.inclusion_contrast:
            raise ValueError(f"StiffnessMapConfig: candidate_contrast must be in (1, inclusion_contrast = "
                             f"{self.inclusion_contrast}], got {self.candidate_contrast}")
        if not 0.0 <= self.min_explained < 1.0:
            raise ValueError(f"StiffnessMapConfig: min_explained must be in [0, 1), got {self.min_explained}")
        check_positive("StiffnessMapConfig", resolution_m=self.resolution_m, tile_cells=self.tile_cells,
                       length_scale_m=self.length_scale_m, prior_std=self.prior_std,
                       reading_noise=self.reading_noise, cell_noise=self.cell_noise,
                       min_indentation_m=self.min_indentation_m,
                       gain_prior_n=self.gain_prior_n, fit_window_m=self.fit_window_m,
                       max_cover_m=self.max_cover_m)
        if not (isinstance(self.margin_cells, int) and self.margin_cells >= 0):
            raise ValueError(f"StiffnessMapConfig: margin_cells must be an integer >= 0, got {self.margin_cells!r}")
        if not 0.0 < self.detection_probability < 1.0:
            raise ValueError(f"StiffnessMapConfig: detection_probability must be in (0, 1), "
                             f"got {self.detection_probability}")
        if not (len(self.diameter_range_m) == 2 and 0.0 < self.diameter_range_m[0] < self.diameter_range_m[1]):
            raise ValueError(f"StiffnessMapConfig: diameter_range_m must be [min, max] with 0 < min < max, "
                             f"got {list(self.diameter_range_m)}")

    @classmethod
    def from_params(cls, params: dict) -> "StiffnessMapConfig":
        return from_params(cls, params, f"{MAP_SECTION} parameters")

    @classmethod
    def load(cls, params_file: str | Path | None = None, **overrides) -> "StiffnessMapConfig":
        return load_section(cls, params_file or config_dir() / PARAMS_FILE, MAP_SECTION, overrides)
