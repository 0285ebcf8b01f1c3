"""From a palpation bag to the examination's figures: coverage, the inclusion map and its centres."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from palpation_ros.config import node_params, read_params_file
from palpation_ros.examination.config import ExaminationConfig
from palpation_ros.examination.coverage import covered_cells
from palpation_ros.examination.grid import TopGrid
from palpation_ros.examination.inclusion_map import InclusionMap, inclusion_map
from palpation_ros.examination.record import TactileRecord, load_record
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom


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
        }


def examine_bag(bag: str | Path, phantom: str | Phantom | None = None, config: ExaminationConfig | None = None,
                teleop_params_file: str | Path | None = None, progress: bool = False) -> Examination:
    """Examine a bag on ``phantom`` (default: the one the bag names, else the teleop params file's), with
    the pad of that params file."""
    config = config or ExaminationConfig.load()
    shared = node_params(read_params_file(teleop_params_file), "/**")
    pad = Pad(PadConfig.from_params(shared))
    if phantom is not None and not isinstance(phantom, Phantom):
        phantom = Phantom.load(phantom)  # a wrong name fails before the bag is read
    record = load_record(bag, config.pose_topic, config.taxel_topic, pad.config.rows, pad.config.cols, progress)
    if phantom is None:
        phantom = Phantom.load(record.phantom or shared.get("phantom", "silicone_block"))
    return examine_record(record, phantom, pad, config, Path(bag))


def examine_record(record: TactileRecord, phantom: Phantom, pad: Pad, config: ExaminationConfig,
                   bag: Path = Path("<in process>")) -> Examination:
    """The examination of readings already in memory (a bag's, or an in-process run's)."""
    grid = TopGrid(phantom, config.grid_resolution_m)
    position, rotation, velocity = record.pad_in(phantom)
    normal = record.normal_n
    covered = covered_cells(grid, pad, position, rotation, normal, config.contact_threshold_n)
    found = inclusion_map(grid, phantom, pad, position, rotation, velocity, normal, config)
    touching = int((normal > config.contact_threshold_n).any(axis=1).sum())
    return Examination(bag, phantom, pad, grid, record, covered, found, touching)
