"""The inclusion map: how much stiffer than its surroundings the phantom answered the pad, over its top face.

Stiffness here is normal force per unit indentation, per taxel and reading: the taxel's normal force
over its area times its indentation, the depth of the taxel centre below the phantom's surface
(along the surface normal) at the pad pose of that reading. Readings enter only while the pad presses
steadily: total normal force above ``press_threshold_n`` (every stroke compares like with like) and
the pad moving along the local surface normal slower than ``max_press_speed_m_s``; and of those, the taxels
whose footprint lies wholly on the top face. The pose and the reading
come from different streams, a few milliseconds apart at best and much more when a loaded machine
stalls the graph and the arm catches up; while the pad sinks or rises fast, that skew turns into a
wrong indentation (a 1 s stall on a 40 s graph run made a 4× "inclusion" of one catch-up). Each
cell gets Σ force / Σ (area · indentation) over every taxel footprint that covered it, a ratio of
sums that weights deep, well-measured presses most and is not thrown by the near-zero indentations at
the edges of contact. The taxels are flat-fielded from the bag itself first (:func:`taxel_gains`).
Both sums are smoothed with the same Gaussian before the division (normalised convolution), which
fills the few cells between taxel rows without blurring the edge of the pressed region into it.

The surroundings are the median stiffness over a ``background_window_m`` square around each cell
(wider than an inclusion's footprint, so an inclusion does not raise its own background, and local,
so a phantom whose thickness varies is compared with its own neighbourhood). The contrast is the
ratio of the two; connected regions of contrast ≥ ``inclusion_contrast`` covering at least
``min_inclusion_area_m2`` are the inclusions, each located at its centroid weighted by the excess
stiffness (contrast − 1).
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from palpation_ros.examination.config import ExaminationConfig
from palpation_ros.examination.grid import TopGrid
from palpation_ros.phantoms.contact import Pad
from palpation_ros.phantoms.phantom import Phantom

# Cells whose smoothed area·indentation is below this share of the typical pressed cell's have too
# little data for a ratio (the rim of the pressed region, the far side of a smoothing kernel).
SUPPORT_FRACTION = 0.1


@dataclasses.dataclass(frozen=True)
class EstimatedInclusion:
    xy_m: np.ndarray        # centre in the phantom frame (x repetition, y stroke)
    peak_contrast: float    # highest stiffness ratio to the surroundings in the region
    area_m2: float          # of the region above the contrast threshold


@dataclasses.dataclass(frozen=True)
class InclusionMap:
    stiffness_pa_per_m: np.ndarray   # grid.shape, NaN where the pad never pressed
    contrast: np.ndarray             # stiffness / its surroundings, NaN where the pad never pressed
    background_pa_per_m: float       # median stiffness over the pressed cells
    pressed_readings: int
    inclusions: list[EstimatedInclusion]


def taxel_depths_m(grid: TopGrid, phantom: Phantom, pad: Pad, position_m: np.ndarray,
                   rotation: np.ndarray) -> np.ndarray:
    """(N, taxels) indentation (m) of each taxel centre below the surface, along its normal; 0 above it."""
    taxels = grid.taxel_points(pad, position_m, rotation)                       # (N, T, 3)
    fields = phantom.sample_fields(taxels[..., :2].reshape(-1, 2))
    surface, normal_z = fields[0].reshape(taxels.shape[:2]), fields[3].reshape(taxels.shape[:2])
    return np.clip((surface - taxels[..., 2]) * normal_z, 0.0, None)           # off the face: surface −1 m


def taxel_gains(normal_n: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
    """(taxels,) flat-field gains: each taxel's force per unit indentation over the whole examination,
    relative to the pad's mean. They take out the skin's per-taxel gain errors and the rim taxels'
    smaller share of the receptive fields, which otherwise print the taxel rows into the map; an
    inclusion is under any one taxel for a small share of the readings, so it barely moves them."""
    gains = normal_n.sum(axis=0) / np.maximum(depth_m.sum(axis=0), 1e-12)
    return gains / gains.mean()


def steady_presses(phantom: Phantom, position_m: np.ndarray, velocity_m_s: np.ndarray, normal_n: np.ndarray,
                   config: ExaminationConfig) -> np.ndarray:
    """(N,) the readings of the map: the pad pressing, and not moving into or out of the surface fast
    (its speed along the local surface normal under the pad centre: sliding over a dome's slope is
    not sinking into it)."""
    surface_normal = phantom.sample_fields(position_m[:, :2])[1:4].T
    return ((normal_n.sum(axis=1) > config.press_threshold_n)
            & (np.abs(np.einsum("ij,ij->i", velocity_m_s, surface_normal)) <= config.max_press_speed_m_s))


def stiffness_map(grid: TopGrid, phantom: Phantom, pad: Pad, position_m: np.ndarray, rotation: np.ndarray,
                  velocity_m_s: np.ndarray, normal_n: np.ndarray, config: ExaminationConfig
                  ) -> tuple[np.ndarray, int]:
    """Normal force per unit indentation (Pa/m) on the grid (NaN where unpressed), and the readings used."""
    pressed = steady_presses(phantom, position_m, velocity_m_s, normal_n, config)
    position_m, rotation, normal_n = position_m[pressed], rotation[pressed], normal_n[pressed]
    if not pressed.any():
        return np.full(grid.shape, np.nan), 0
    depth = taxel_depths_m(grid, phantom, pad, position_m, rotation)
    normal_n = normal_n / taxel_gains(normal_n, depth)
    cells_total = int(np.prod(grid.shape))
    force = np.zeros(cells_total)
    area_depth = np.zeros(cells_total)
    area_m2 = pad.config.taxel_pitch_m ** 2
    for part, cells in grid.footprint_cells(pad, position_m, rotation):
        # Only taxels wholly on the face: one hanging over the edge reads a fraction of its patch
        # against its centre's indentation (a replay's last line 2 mm over the +x edge printed two
        # false "inclusions" along it).
        valid = np.broadcast_to((cells >= 0).all(axis=2, keepdims=True), cells.shape)
        k = cells.shape[2]
        force += np.bincount(cells[valid], np.repeat(normal_n[part], k).reshape(cells.shape)[valid], cells_total)
        area_depth += np.bincount(cells[valid], np.repeat(area_m2 * depth[part], k).reshape(cells.shape)[valid],
                                  cells_total)
    sigma = config.map_smoothing_m / grid.cell_m
    force = ndimage.gaussian_filter(force.reshape(grid.shape), sigma, mode="constant")
    area_depth = ndimage.gaussian_filter(area_depth.reshape(grid.shape), sigma, mode="constant")
    positive = area_depth[area_depth > 0]
    if positive.size == 0:
        return np.full(grid.shape, np.nan), int(pressed.sum())
    supported = area_depth > SUPPORT_FRACTION * np.median(positive)
    stiffness = np.where(supported, force / np.where(supported, area_depth, 1.0), np.nan)
    return stiffness, int(pressed.sum())


def contrast_map(grid: TopGrid, stiffness: np.ndarray, config: ExaminationConfig) -> tuple[np.ndarray, float]:
    """Stiffness over the median of its surroundings (NaN where unpressed), and the overall median.

    What is compared is the stiffness times the silicone's thickness under the cell
    (``grid.thickness_m``), the column's modulus: a soft column's stiffness goes as E / thickness, so
    a dome's thin rim would otherwise read as stiffer than its crown, by 4× on breast_dome, and a
    stroke there as stiffer than its neighbour a line further in. On a block of even thickness the
    contrast is the stiffness's own."""
    pressed = np.isfinite(stiffness)
    if not pressed.any():
        return np.full(grid.shape, np.nan), float("nan")
    background_stiffness = float(np.median(stiffness[pressed]))
    stiffness = stiffness * grid.thickness_m
    overall = float(np.median(stiffness[pressed]))
    window = np.maximum(1, np.round(config.background_window_m / grid.cell_m)).astype(int) | 1
    # Unpressed cells count as typical ones, so a cell at the rim of the pressed region has a background.
    background = ndimage.median_filter(np.where(pressed, stiffness, overall), size=tuple(window), mode="nearest")
    return np.where(pressed, stiffness / background, np.nan), background_stiffness


def find_inclusions(grid: TopGrid, contrast: np.ndarray, config: ExaminationConfig) -> list[EstimatedInclusion]:
    """Regions of the contrast map above the threshold, largest peak first (see the module docstring)."""
    excess = np.nan_to_num(contrast, nan=0.0)
    labels, count = ndimage.label(excess >= config.inclusion_contrast)
    cell_area = float(np.prod(grid.cell_m))
    gx, gy = np.meshgrid(grid.x_m, grid.y_m, indexing="ij")
    found = []
    for label in range(1, count + 1):
        region = labels == label
        area = region.sum() * cell_area
        if area < config.min_inclusion_area_m2:
            continue
        weight = (excess - 1.0) * region
        centre = np.array([(weight * gx).sum(), (weight * gy).sum()]) / weight.sum()
        found.append(EstimatedInclusion(centre, float(excess[region].max()), float(area)))
    return sorted(found, key=lambda inc: -inc.peak_contrast)


def inclusion_map(grid: TopGrid, phantom: Phantom, pad: Pad, position_m: np.ndarray, rotation: np.ndarray,
                  velocity_m_s: np.ndarray, normal_n: np.ndarray, config: ExaminationConfig) -> InclusionMap:
    """The whole map from phantom-frame pad poses (N, 3), (N, 3, 3), velocities (N, 3) and taxel normal
    forces (N, taxels)."""
    stiffness, pressed = stiffness_map(grid, phantom, pad, position_m, rotation, velocity_m_s, normal_n, config)
    contrast, background = contrast_map(grid, stiffness, config)
    return InclusionMap(stiffness, contrast, background, pressed, find_inclusions(grid, contrast, config))
