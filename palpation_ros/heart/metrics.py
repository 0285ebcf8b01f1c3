"""The two error measures of every heart-motion figure, both in mm.

- **3D RMSE**: the root of the mean squared Euclidean distance, ``sqrt(mean |e|²)`` (this project's
  figures, and the tracking RMSE of seed 001's Eq. 8);
- **per-axis RMSE**: the mean of the x, y and z RMSEs. Seed 001's prediction table (§4.1–4.3, Eq. 6)
  is in this one: its figures' per-sample MSE peaks (0.038 mm² for the phantom's LSTM) are far below
  what a 3D error of its 0.111 mm would reach, and 0.111 mm lies below the phantom's 3D
  predictability floor (0.186 mm) but at its per-axis share (≈ 0.186 / √3); see docs/heart.md.

For an error of equal spread on the three axes the per-axis RMSE is the 3D one / √3.
"""
from __future__ import annotations

import numpy as np


def rmse(error_mm: np.ndarray) -> tuple[float, list[float]]:
    """(3D RMSE, [x, y, z] RMSE) in mm of an M × 3 array of position errors."""
    squared = np.asarray(error_mm, dtype=float) ** 2
    return float(np.sqrt(squared.sum(axis=1).mean())), np.sqrt(squared.mean(axis=0)).tolist()


def per_axis_rmse(error_mm: np.ndarray) -> float:
    """The mean of the x, y and z RMSEs (mm) of an M × 3 array of position errors (seed 001's table)."""
    return float(np.mean(rmse(error_mm)[1]))
