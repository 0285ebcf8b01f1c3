"""Surface coverage: the share of the phantom's top face that the pad touched, at its footprint.

A taxel touches at a reading when its normal force exceeds ``contact_threshold_n``; the cells under
its pitch × pitch square at the pad pose of that reading are then covered. At 100 Hz readings and at
most ~1 cm/s of sliding the pad moves ~0.1 mm between readings, so a stroke's swath has no gaps.
"""
from __future__ import annotations

import numpy as np

from palpation_ros.examination.grid import TopGrid
from palpation_ros.phantoms.contact import Pad


def covered_cells(grid: TopGrid, pad: Pad, position_m: np.ndarray, rotation: np.ndarray, normal_n: np.ndarray,
                  contact_threshold_n: float) -> np.ndarray:
    """Boolean map (``grid.shape``) of the cells touched; poses in the phantom frame, ``normal_n`` (N, taxels)."""
    covered = np.zeros(int(np.prod(grid.shape)), dtype=bool)
    touching = normal_n > contact_threshold_n
    some = touching.any(axis=1)
    touching = touching[some]
    for part, cells in grid.footprint_cells(pad, position_m[some], rotation[some]):
        hit = cells[touching[part]]
        covered[hit[hit >= 0]] = True
    return covered.reshape(grid.shape)
