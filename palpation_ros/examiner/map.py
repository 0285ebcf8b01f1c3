"""What the examiner reads of the stiffness map, behind one small interface (``SurveyMap``).

The map is ``examination/stiffness_map.StiffnessMap`` (the one ``palpation examine`` and the live
node use), given the surveyed surface where it would take a phantom: its indentations and its top
face are the camera's, not the definition's.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from palpation_ros.examination.config import ExaminationConfig, StiffnessMapConfig
from palpation_ros.examination.grid import TopGrid
from palpation_ros.examination.record import TactileRecord
from palpation_ros.examination.stiffness_map import StiffnessMap
from palpation_ros.examiner.surface import SurveyedSurface
from palpation_ros.sensors.tactile import TactileConfig


@dataclasses.dataclass(frozen=True)
class FoundInclusion:
    """An inclusion of the report: centre (x, y, z) in the phantom frame (z: the surface's height
    there less ``depth_m``), diameter and depth (surface to centre) or None where the map's fit could
    not constrain them, and the map's confidence (its largest P(inclusion) over the region)."""

    centre_m: np.ndarray
    diameter_m: float | None
    depth_m: float | None
    confidence: float

    def as_dict(self) -> dict:
        return {"x_m": float(self.centre_m[0]), "y_m": float(self.centre_m[1]), "z_m": float(self.centre_m[2]),
                "diameter_m": self.diameter_m, "depth_m": self.depth_m, "confidence": self.confidence}


@dataclasses.dataclass(frozen=True)
class MapState:
    """What the examiner reads of the map: on ``grid`` (the surveyed top), P(inclusion), the posterior
    mean and standard deviation of the log stiffness ratio and the level it is classified against
    (log of the inclusion contrast), NaN off the top; the inclusions found."""

    grid: TopGrid
    probability: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    level: float
    inclusions: list[FoundInclusion]


class SurveyMap:
    """The stiffness map of the examination (``stiffness_map.StiffnessMap``) on the surveyed surface,
    behind the two calls the examiner makes: ``add`` a run's readings, ``state`` now."""

    def __init__(self, surface: SurveyedSurface, pad, tactile: TactileConfig, examination: ExaminationConfig,
                 map_config: StiffnessMapConfig):
        self.surface, self.examination = surface, examination
        self.map = StiffnessMap(surface, pad, tactile, examination, map_config)

    def add(self, record: TactileRecord) -> int:
        return self.map.add_record(record) if len(record.time_s) else 0

    def state(self) -> MapState:
        snapshot = self.map.snapshot()
        return MapState(snapshot.grid, snapshot.inclusion_probability, snapshot.log_ratio_mean,
                        snapshot.log_ratio_std, float(np.log(self.map.config.inclusion_contrast)),
                        found_inclusions(snapshot.inclusions, self.surface))


def found_inclusions(inclusions, surface) -> list[FoundInclusion]:
    """The map's inclusions (``MapInclusion``) placed in 3D under ``surface`` (a phantom or a surveyed surface)."""
    found = []
    for inc in inclusions:
        fit = inc.fit
        surface_z = float(surface.sample_fields(np.atleast_2d(inc.xy_m))[0, 0])
        depth = fit.depth_m if fit is not None else None
        found.append(FoundInclusion(np.r_[inc.xy_m, surface_z - (depth or 0.0)],
                                    fit.diameter_m if fit is not None else None, depth, inc.confidence))
    return found

