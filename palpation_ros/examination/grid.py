"""Square cells over a phantom's top face, and the pad's taxel footprints rasterised onto them.

The grid covers the phantom's footprint in its own frame (x repetition, y stroke). Each cell carries
the area of the top surface over it (``cell_area_m2``): its base area times √(1 + |∇h|²) over the
top surface (``Phantom.on_top``: a block's face, a dome's cap), zero elsewhere, so shares of the top
are by area on the surface, a dome's slopes counted at their true size. A taxel's footprint is its pitch × pitch square on the pad
face, and it covers the cells whose centres it contains. It is rasterised by sampling the square
shrunk by half a cell on each side at no more than half a cell: then each cell whose centre lies
under the square holds a sample, and (for a square aligned with the grid, as a pad pressing straight
down is) no other cell does, so a footprint's area is right to within the rounding of its edges.
"""
from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from palpation_ros.phantoms.contact import Pad
from palpation_ros.phantoms.phantom import Phantom

CHUNK_READINGS = 512  # readings rasterised at once: (512, 24 taxels, ~100 points) stays ~10 MB


class TopGrid:
    """``shape`` cells over the phantom's top face; cell (i, j) spans x from ``origin_m[0] + i·dx``."""

    def __init__(self, phantom: Phantom, resolution_m: float):
        self.size_m = np.asarray(phantom.size_m, float)
        self.shape = tuple(np.maximum(1, np.round(self.size_m / resolution_m)).astype(int))
        self.cell_m = self.size_m / self.shape      # (dx, dy), the resolution fitted to the face exactly
        self.origin_m = -self.size_m / 2
        centres = np.stack(np.meshgrid(self.x_m, self.y_m, indexing="ij"), axis=-1)
        self.cell_area_m2 = (np.prod(self.cell_m) * phantom.surface_area_factor(centres)
                             * phantom.on_top(centres))      # (shape) top surface over each cell, 0 off it
        self.area_m2 = float(self.cell_area_m2.sum())       # of the top surface
        # The silicone's thickness under each cell centre (its surface height over the base), m.
        self.thickness_m = phantom.sample_fields(centres.reshape(-1, 2))[0].reshape(self.shape)

    @property
    def x_m(self) -> np.ndarray:
        return self.origin_m[0] + (np.arange(self.shape[0]) + 0.5) * self.cell_m[0]

    @property
    def y_m(self) -> np.ndarray:
        return self.origin_m[1] + (np.arange(self.shape[1]) + 0.5) * self.cell_m[1]

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(x min, x max, y min, y max), for plotting."""
        return (self.origin_m[0], -self.origin_m[0], self.origin_m[1], -self.origin_m[1])

    def cell_of(self, xy_m: np.ndarray) -> np.ndarray:
        """Flat cell index (row-major over ``shape``) of phantom-frame points, −1 off the face."""
        ij = np.floor((np.asarray(xy_m) - self.origin_m) / self.cell_m).astype(int)
        inside = np.all((ij >= 0) & (ij < self.shape), axis=-1)
        return np.where(inside, ij[..., 0] * self.shape[1] + ij[..., 1], -1)

    def footprint_points(self, pad: Pad) -> np.ndarray:
        """(taxels, K, 2) pad-frame points sampling each taxel's square, shrunk by half a cell, at ≤ half a cell."""
        cell = self.cell_m.min()
        span = max(pad.config.taxel_pitch_m - cell, 0.0)
        offsets = np.linspace(-span / 2, span / 2, int(np.ceil(span / (0.5 * cell))) + 1)
        ox, oy = np.meshgrid(offsets, offsets, indexing="ij")
        return pad.taxel_xy[:, None, :] + np.c_[ox.ravel(), oy.ravel()][None, :, :]

    def footprint_cells(self, pad: Pad, position_m: np.ndarray, rotation: np.ndarray
                        ) -> Iterator[tuple[slice, np.ndarray]]:
        """For phantom-frame pad poses (N, 3), (N, 3, 3): chunks (readings, cells (n, taxels, K)), −1 off the face."""
        points = self.footprint_points(pad)
        flat = points.reshape(-1, 2)
        for start in range(0, len(position_m), CHUNK_READINGS):
            part = slice(start, min(start + CHUNK_READINGS, len(position_m)))
            # Pad-frame (x, y, 0) to the phantom frame: R[:2, :2] · (x, y) + p, keeping x and y.
            xy = flat @ rotation[part, :2, :2].transpose(0, 2, 1) + position_m[part, None, :2]
            yield part, self.cell_of(xy).reshape(len(xy), *points.shape[:2])

    def taxel_points(self, pad: Pad, position_m: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """(N, taxels, 3) phantom-frame positions of the taxel centres for the poses."""
        return pad.taxel_xy @ rotation[:, :, :2].transpose(0, 2, 1) + position_m[:, None, :]
