"""Where to palpate: the coarse pass's slides, the grid's presses, and the adaptive presses' acquisition.

All in the phantom frame on the surveyed surface (``surface.SurveyedSurface``), on the map's cells
(``map.MapState``); docs/examination.md ("Adaptive examination") gives the reasons.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from palpation_ros.examination.grid import TopGrid
from palpation_ros.examiner.config import ExaminerConfig
from palpation_ros.examiner.map import MapState
from palpation_ros.examiner.palpations import Touch
from palpation_ros.examiner.surface import SurveyedSurface


def line_axis(surface: SurveyedSurface) -> np.ndarray:
    """The direction of the slides and of the grid's rows (phantom frame, unit): of the phantom's
    axes and their senses, the one nearest the pad's world x at the ready pose, so the wrist does
    not turn. Lines along the top's longer extent would be fewer, but a pad yawed 90° from the ready
    pose tilts over a dome's flanks with the wrist at joint 6's limit: there the arm stopped 16 mm
    short of a press and dragged the pad through the flank at up to 18 N (generator seed 5's
    phantom 2); yawed as at the ready pose, 5.9 N at most."""
    axes = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    return axes[int(np.argmax((surface.rotation[:2, :2] @ axes.T)[0]))]


def interleaving_angle_rad(pad) -> float:
    """The pad's yaw to its slide that spreads its taxels' tracks evenly: rows × cols taxels at pitch
    p, the pad's x (its rows) turned by φ from the slide, put taxel (i, j) at p·(i sin φ + j cos φ)
    across it; tan φ = 1 / rows makes that p·cos φ·(i / rows + j), every track its own, p·cos φ / rows
    apart (1.1 mm for 4 × 6 at 4.7 mm), where an aligned pad leaves its cols tracks p apart."""
    return float(np.arctan(1.0 / pad.config.rows))


def rotate(vector: np.ndarray, angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([c * vector[0] - s * vector[1], s * vector[0] + c * vector[1]])


def pad_half_extent_across(pad_size_m: np.ndarray, pad_x: np.ndarray, direction: np.ndarray) -> float:
    """Half the extent (m) of the pad (x along ``pad_x``) along the phantom-frame unit ``direction``."""
    pad_y = np.array([-pad_x[1], pad_x[0]])
    return float(abs(direction @ pad_x) * pad_size_m[0] + abs(direction @ pad_y) * pad_size_m[1]) / 2


def feasible_centres(surface: SurveyedSurface, pad_size_m: np.ndarray, pad_x: np.ndarray, step_m: float,
                     overhang_m: float = 0.0) -> np.ndarray:
    """Pad centres (N, 2) on a ``step_m`` lattice where the pad (x along ``pad_x``) lies on the top,
    but for up to ``overhang_m`` over its edge."""
    lo = surface.top_centre_m - surface.top_half_extent_m
    hi = surface.top_centre_m + surface.top_half_extent_m
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0] + 1e-9, step_m), np.arange(lo[1], hi[1] + 1e-9, step_m),
                         indexing="ij")
    xy = np.c_[gx.ravel(), gy.ravel()]
    return xy[surface.pad_fits(xy, np.maximum(np.asarray(pad_size_m) / 2 - overhang_m, 0.0), pad_x)]


def survey_lines(surface: SurveyedSurface, pad, line: np.ndarray, pad_x: np.ndarray, step_m: float,
                 overhang_m: float) -> list[Touch]:
    """The coarse pass: slides along ``line`` with the pad's x along ``pad_x``, ``cols`` taxel tracks
    × cos φ apart (the pad's interleaved tracks of one slide, ``interleaving_angle_rad``, then those of
    the next), the outermost with the pad's edge on the top's; each from end to end of where the pad
    lies on the top (but for ``overhang_m``: the turned pad's trailing taxels then reach the edge),
    in alternate senses. A line on which the pad fits nowhere (a cap's far chords) moves inwards
    until it does."""
    across = np.array([-line[1], line[0]])
    pitch, cols = pad.config.taxel_pitch_m, pad.config.cols
    spacing = cols * pitch * float(abs(np.array([-pad_x[1], pad_x[0]]) @ across))
    # The outermost tracks a cell of the surface model inside the top's edge (its extent is the cloud's).
    reach = (float(np.abs(surface.top_half_extent_m @ np.abs(across)))
             - pad_half_extent_across(pad.size_m, pad_x, across) - surface.resolution_m)
    count = max(1, int(np.ceil((2 * max(reach, 0.0) - surface.resolution_m) / spacing)) + 1)
    offsets = np.linspace(-reach, reach, count) if count > 1 else np.zeros(1)
    centres = feasible_centres(surface, pad.size_m, pad_x, step_m, overhang_m)
    if not len(centres):
        raise ValueError(f"the pad ({pad.size_m.tolist()} m) fits nowhere on the surveyed top")
    rel = centres - surface.top_centre_m
    position, offset_of = rel @ line, np.round((rel @ across) / step_m).astype(int)
    rows = np.unique(offset_of)
    spans = np.array([np.ptp(position[offset_of == row]) for row in rows])
    lines = []
    for offset in offsets:
        # The row of feasible centres nearest this offset whose span is within a pad's length of the
        # longest span up to a third of a spacing inwards (a cap's far chord: a little further in).
        inward = rows * step_m * np.sign(offset or 1.0)
        window = (inward <= abs(offset) + step_m / 2) & (inward >= abs(offset) - spacing / 3)
        if not window.any():
            window = np.abs(rows * step_m - offset) == np.abs(rows * step_m - offset).min()
        good = window & (spans >= spans[window].max() - pad.size_m[0])
        row = rows[good][np.argmin(np.abs(rows[good] * step_m - offset))]
        on = offset_of == row
        start, end = centres[on][np.argmin(position[on])], centres[on][np.argmax(position[on])]
        lines.append(Touch(start, end) if len(lines) % 2 == 0 else Touch(end, start))
    return lines


def grid_presses(surface: SurveyedSurface, pad, line: np.ndarray, step_m: float) -> tuple[list[Touch], np.ndarray]:
    """The grid: a lattice over the top with the pad's footprint as spacing (the pad's x along
    ``line``: ``pad.size_m`` along and across it), centred on the top, so the footprints tile it. As
    many nodes as cover the top's extent but for a taxel pitch (the half pitch along each edge that no
    taxel centre reads); a node where the pad does not lie wholly on the top moves to the nearest
    centre where it does, and one that lands within a third of a spacing of another (a cap's
    corners) is dropped. Returns
    the presses in boustrophedon order and the lattice's spacing (m, along and across ``line``)."""
    across = np.array([-line[1], line[0]])
    spacing = np.asarray(pad.size_m, float)[:2]
    half_extent = np.array([surface.top_half_extent_m @ np.abs(line), surface.top_half_extent_m @ np.abs(across)])
    counts = np.maximum(1, np.ceil((2 * half_extent - pad.config.taxel_pitch_m) / spacing)).astype(int)
    centres = feasible_centres(surface, pad.size_m, line, step_m)
    if not len(centres):
        raise ValueError(f"the pad ({pad.size_m.tolist()} m) fits nowhere on the surveyed top")
    presses: list[np.ndarray] = []
    for j in range(counts[1]):
        row = []
        for i in range(counts[0]):
            node = (surface.top_centre_m + ((i - (counts[0] - 1) / 2) * spacing[0]) * line
                    + ((j - (counts[1] - 1) / 2) * spacing[1]) * across)
            rel = centres - node
            nearest = (node if surface.pad_fits(node[None], spacing / 2, line)[0] else
                       centres[int(np.argmin(np.abs(rel @ line) / spacing[0] + np.abs(rel @ across) / spacing[1]))])
            if all(np.abs((nearest - xy) @ line) > spacing[0] / 3 or np.abs((nearest - xy) @ across) > spacing[1] / 3
                   for xy in presses + row):
                row.append(nearest)
        presses += row if j % 2 == 0 else row[::-1]
    return [Touch(xy) for xy in presses], spacing


def straddle(state: MapState, beta: float) -> np.ndarray:
    """The level-set straddle (Bryan et al., NIPS 2005) of each cell: β·σ − |μ − level|, > 0 where the
    cell may lie on either side of the inclusion threshold; NaN off the top."""
    return beta * state.std - np.abs(state.mean - state.level)


def unresolved(state: MapState, config: ExaminerConfig, reachable: np.ndarray, min_area_m2: float) -> np.ndarray:
    """Reachable cells neither classified (P(inclusion) < p_low or > p_high) nor at the map's floor
    (std <= resolved_std: what more readings there no longer narrow), where such cells hold a disc of
    ``min_area_m2`` (the smallest inclusion the map reports: a thinner or smaller patch, such as the
    one-cell rims a surface's edge leaves, cannot hide one). ``min_area_m2`` 0: every such cell."""
    p = state.probability
    classified = (p < config.p_low) | (p > config.p_high) | (state.std <= config.resolved_std)
    cells = reachable & np.isfinite(p) & ~classified
    if min_area_m2 <= 0:
        return cells
    radius = np.sqrt(min_area_m2 / np.pi) / state.grid.cell_m
    half = np.floor(radius).astype(int)
    di, dj = np.meshgrid(np.arange(-half[0], half[0] + 1), np.arange(-half[1], half[1] + 1), indexing="ij")
    disc = (di / max(radius[0], 1e-9)) ** 2 + (dj / max(radius[1], 1e-9)) ** 2 <= 1.0
    return ndimage.binary_opening(cells, disc)


def footprint_kernel(grid: TopGrid, pad_size_m: np.ndarray, pad_x: np.ndarray) -> np.ndarray:
    """The cells under a pad centred on a cell (x along ``pad_x``), as a boolean kernel (odd sides)."""
    half = np.ceil(np.sqrt((np.asarray(pad_size_m[:2]) ** 2).sum()) / 2 / grid.cell_m).astype(int)
    di, dj = np.meshgrid(np.arange(-half[0], half[0] + 1), np.arange(-half[1], half[1] + 1), indexing="ij")
    offsets = np.stack([di * grid.cell_m[0], dj * grid.cell_m[1]], axis=-1)
    pad_y = np.array([-pad_x[1], pad_x[0]])
    return (np.abs(offsets @ pad_x) <= pad_size_m[0] / 2) & (np.abs(offsets @ pad_y) <= pad_size_m[1] / 2)


def choose_presses(state: MapState, candidates: np.ndarray, score: np.ndarray, pad_size_m: np.ndarray,
                   pad_x: np.ndarray, count: int) -> list[np.ndarray]:
    """Up to ``count`` press centres among ``candidates`` (N, 2) with the largest summed ``score``
    (cells) under the pad's footprint, each footprint's cells taken out before the next is chosen."""
    grid = state.grid
    score = np.nan_to_num(score, nan=0.0).copy()
    kernel = footprint_kernel(grid, pad_size_m, pad_x)
    cells = grid.cell_of(candidates)
    candidates, cells = candidates[cells >= 0], cells[cells >= 0]
    chosen = []
    for _ in range(count):
        values = ndimage.correlate(score, kernel.astype(float), mode="constant").ravel()[cells]
        if not len(values) or values.max() <= 0:
            break
        best = int(np.argmax(values))
        chosen.append(candidates[best])
        taken = np.zeros(grid.shape, dtype=bool)
        taken.ravel()[cells[best]] = True
        score[ndimage.binary_dilation(taken, kernel)] = 0.0
    return chosen


def nearest_first(points: list[np.ndarray], start: np.ndarray) -> list[np.ndarray]:
    """``points`` in the order a greedy nearest-neighbour tour from ``start`` visits them."""
    left, here, order = list(points), np.asarray(start, float), []
    while left:
        nearest = int(np.argmin([np.linalg.norm(p - here) for p in left]))
        here = left.pop(nearest)
        order.append(here)
    return order


def taxel_reach(grid: TopGrid, centres: np.ndarray, pad, pad_x: np.ndarray) -> np.ndarray:
    """The cells (grid.shape) under a taxel centre of a pad at any of ``centres`` (N, 2): the map reads
    a taxel at its centre, so not the half pitch along the pad's rim."""
    at = np.zeros(grid.shape, dtype=bool)
    cells = grid.cell_of(np.reshape(centres, (-1, 2)))
    at.ravel()[cells[cells >= 0]] = True
    return ndimage.binary_dilation(at, footprint_kernel(grid, pad.size_m - pad.config.taxel_pitch_m, pad_x))


def reachable_cells(grid: TopGrid, candidates: np.ndarray, pad, pad_x: np.ndarray) -> np.ndarray:
    """The cells a taxel's centre reaches from some feasible pad pose (grid.shape), a half pitch in
    from the top's edge: only a taxel wholly on the top is read."""
    pitch = pad.config.taxel_pitch_m
    inner = ndimage.binary_erosion(grid.cell_area_m2 > 0,
                                   np.ones(np.maximum(1, np.round(pitch / grid.cell_m)).astype(int) | 1, dtype=bool))
    return taxel_reach(grid, candidates, pad, pad_x) & inner
