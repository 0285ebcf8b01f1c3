"""The error measure of every heart-motion figure: 3D Euclidean RMSE, as the seed reports it."""
from __future__ import annotations

import numpy as np


def rmse(error_mm: np.ndarray) -> tuple[float, list[float]]:
    """(3D RMSE, [x, y, z] RMSE) in mm of an M × 3 array of position errors."""
    squared = np.asarray(error_mm, dtype=float) ** 2
    return float(np.sqrt(squared.sum(axis=1).mean())), np.sqrt(squared.mean(axis=0)).tolist()
