"""From a palpation bag to the examination's figures: coverage, the inclusion map and its centres."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from palpation_ros.config import node_params, read_params_file
from palpation_ros.examination.config import ExaminationConfig, StiffnessMapConfig
from palpation_ros.examination.coverage import covered_cells
from palpation_ros.examination.grid import TopGrid
from palpation_ros.examination.inclusion_map import InclusionMap, inclusion_map
from palpation_ros.examination.record import TactileRecord, load_record
from palpation_ros.examination.stiffness_map import MapSnapshot, StiffnessMap
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sensors.tactile import TactileConfig

SIZE_MATCH_M = 0.005   # a map inclusion this near a true one is its estimate (issue 25's recall radius)


@dataclasses.dataclass(frozen=True)
class Examination:
    bag: Path
    phantom: Phantom
    pad: Pad
    grid: TopGrid
    record: TactileRecord
    covered: np.ndarray        # grid.shape, bool
    map: InclusionMap
    contact_readings: int      # readings with at least one taxel touching
    stiffness_map: MapSnapshot | None = None   # the Gaussian-process map of the same readings

    @property
    def coverage(self) -> float:
        """Share (0–1) of the top surface's area the pad touched."""
        return float((self.covered * self.grid.cell_area_m2).sum() / self.grid.area_m2)

    def true_inclusion_errors_m(self) -> list[float | None]:
        """Per inclusion of the phantom definition, the distance (m) to the nearest estimated centre."""
        estimates = np.array([inc.xy_m for inc in self.map.inclusions]).reshape(-1, 2)
        return [float(np.linalg.norm(estimates - inc.center_m[:2], axis=1).min()) if len(estimates) else None
                for inc in self.phantom.inclusions]

    def summary(self) -> dict:
        """The JSON of ``palpation examine`` (metres, newtons, pascals per metre)."""
        record = self.record
        errors = self.true_inclusion_errors_m()
        return {
            "bag": str(self.bag),
            "phantom": self.phantom.name,
            "coverage": self.coverage,
            "inclusions": [{"x": float(inc.xy_m[0]), "y": float(inc.xy_m[1])} for inc in self.map.inclusions],
            "inclusion_contrast": [inc.peak_contrast for inc in self.map.inclusions],
            "inclusion_area_m2": [inc.area_m2 for inc in self.map.inclusions],
            "true_inclusions": [{"x": float(inc.center_m[0]), "y": float(inc.center_m[1]), "error_m": err}
                                for inc, err in zip(self.phantom.inclusions, errors)],
            "grid_resolution_m": self.grid.cell_m.tolist(),
            "top_area_m2": self.grid.area_m2,
            "background_stiffness_pa_per_m": self.map.background_pa_per_m,
            "readings": len(record.time_s),
            "contact_readings": self.contact_readings,
            "pressed_readings": self.map.pressed_readings,
            "duration_s": float(record.time_s[-1]),
            "truncated": record.truncated,
            "stalled_readings": record.stalled_readings,
            **({"stiffness_map": self.stiffness_map_summary()} if self.stiffness_map is not None else {}),
        }

    def stiffness_map_summary(self) -> dict:
        """The ``stiffness_map`` key of the JSON: the Gaussian-process map's inclusions (centre, diameter,
        depth to the centre, silicone over it, confidence) and, per inclusion of the phantom definition,
        the distance to the nearest one and, when it is within ``SIZE_MATCH_M``, its diameter and depth
        errors (estimate − truth, m)."""
        snapshot = self.stiffness_map
        found = [inc.as_dict() for inc in snapshot.inclusions]
        truth = []
        for inc in self.phantom.inclusions:
            entry = {"x": float(inc.center_m[0]), "y": float(inc.center_m[1]), "diameter_m": inc.diameter_m,
                     "depth_m": inc.depth_m, "error_m": None, "diameter_error_m": None, "depth_error_m": None}
            if found:
                nearest = min(found, key=lambda f: np.hypot(f["x"] - inc.center_m[0], f["y"] - inc.center_m[1]))
                entry["error_m"] = float(np.hypot(nearest["x"] - inc.center_m[0], nearest["y"] - inc.center_m[1]))
                if nearest["diameter_m"] is not None and entry["error_m"] <= SIZE_MATCH_M:
                    entry["diameter_error_m"] = nearest["diameter_m"] - inc.diameter_m
                    entry["depth_error_m"] = nearest["depth_m"] - inc.depth_m
            truth.append(entry)
        return {"inclusions": found, "true_inclusions": truth, "resolution_m": snapshot.grid.cell_m.tolist(),
                "background_modulus_pa": snapshot.background_modulus_pa, "readings": snapshot.readings,
                "observed_cells": int(snapshot.observed.sum())}


def examine_bag(bag: str | Path, phantom: str | Phantom | None = None, config: ExaminationConfig | None = None,
                teleop_params_file: str | Path | None = None, progress: bool = False,
                map_config: StiffnessMapConfig | None = None) -> Examination:
    """Examine a bag on ``phantom`` (default: the one the bag names, else the teleop params file's), with
    the pad and the skin of that params file."""
    config = config or ExaminationConfig.load()
    sections = read_params_file(teleop_params_file)
    shared = node_params(sections, "/**")
    pad = Pad(PadConfig.from_params(shared))
    if phantom is not None and not isinstance(phantom, Phantom):
        phantom = Phantom.load(phantom)  # a wrong name fails before the bag is read
    record = load_record(bag, config.pose_topic, config.taxel_topic, pad.config.rows, pad.config.cols, progress)
    if phantom is None:
        phantom = Phantom.load(record.phantom or shared.get("phantom", "silicone_block"))
    tactile = TactileConfig.from_params(node_params(sections, "tactile_sensor"))
    return examine_record(record, phantom, pad, config, Path(bag), map_config, tactile)


def examine_record(record: TactileRecord, phantom: Phantom, pad: Pad, config: ExaminationConfig,
                   bag: Path = Path("<in process>"), map_config: StiffnessMapConfig | None = None,
                   tactile: TactileConfig | None = None) -> Examination:
    """The examination of readings already in memory (a bag's, or an in-process run's); ``map_config``
    and ``tactile`` default to config/examination.yaml's and config/teleop.yaml's."""
    grid = TopGrid(phantom, config.grid_resolution_m)
    position, rotation, velocity = record.pad_in(phantom)
    normal = record.normal_n
    covered = covered_cells(grid, pad, position, rotation, normal, config.contact_threshold_n)
    found = inclusion_map(grid, phantom, pad, position, rotation, velocity, normal, config)
    touching = int((normal > config.contact_threshold_n).any(axis=1).sum())
    if tactile is None:
        tactile = TactileConfig.from_params(node_params(read_params_file(), "tactile_sensor"))
    stiffness = StiffnessMap(phantom, pad, tactile, config, map_config or StiffnessMapConfig.load())
    stiffness.add_record(record)
    return Examination(bag, phantom, pad, grid, record, covered, found, touching, stiffness.snapshot())
