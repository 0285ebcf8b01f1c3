"""A Bayesian stiffness map of the phantom's top surface, fed reading by reading: one implementation for
``palpation examine`` (a bag's readings in one go) and a live node (one at a time), giving the same map.

**Readings.** Each tactile reading comes with the pad pose (phantom frame). It enters under the
inclusion map's gating (``inclusion_map.steady_presses``: pressing above ``press_threshold_n``, slow
along the surface normal), and of its taxels those wholly on the top face and indented at least
``min_indentation_m``. A taxel's apparent modulus is its force over the force it would read at the
same pose on inclusion-free silicone of unit modulus (``_unit_readings``: each pad sample's
neo-Hookean pressure of ``contact.py`` at its own indentation and the silicone's thickness under it,
through the skin's receptive fields). For plain gel that is the gel's modulus exactly, however deep
the press, however thick the silicone (a dome's thin rim and its crown read alike) and however little
of a taxel's field touches; over an inclusion the column is shorter and the modulus higher. The
taxels' own gain errors are flat-fielded from the readings so far (``_gains``), so a reading's value
never changes once it is in.

**Cells.** Readings are aggregated into the map's cells (``resolution_m``) at their taxel centres:
per cell Σ F/g, Σ u (the unit-modulus force), Σ u² and the u-weighted position and indentation, so
the map's size is bounded by the face, not by the run (a live run brings 2400 taxel readings a
second). A cell's observation is the log of Σ F/g / Σ u at its u-weighted mean position, with
variance ``reading_noise² · Σu²/(Σu)² + cell_noise²``: the sensor noise over the cell's effective
number of readings, plus what more readings do not average out (consecutive readings of one pass
are the same taxel over the same silicone).

**The Gaussian process** (scikit-learn's ``GaussianProcessRegressor``, fixed hyperparameters: a
refit gives the same map whatever came before) is over the log of the modulus ratio to the
background, the median of the cells' observations: prior mean 0 (ratio 1), Matérn ν = 5/2 of length
``length_scale_m`` and standard deviation ``prior_std``, each cell's variance as its noise. The face
is cut into tiles of ``tile_cells``; each tile's process sees the cells within ``margin_cells`` of
it, so an update refits only the tiles new readings touched, in a time independent of the run's
length. The background is not part of a fit: each tile is fitted to [y, 1] at once and the mean of
y − b is m_y − b·m_1, exact for any later b.

**Inclusions** are tested region by region. The candidates are the connected regions where
P(ratio > ``candidate_contrast``, lower than the map's ``inclusion_contrast``) under the posterior is at
least ``detection_probability``, covering ``min_inclusion_area_m2``; each gets the centre, diameter and
cover of the least-squares fit of the forward model's profile (``inclusion_model.py``) to the cells
around it. A candidate is an inclusion when that sphere explains at least ``min_explained`` of its
cells' chi-square about the background: a small deep sphere's weak but round bump does, an edge's
or a rim's ridge, or a blob of a few cells, does not. One the fit cannot constrain is judged by the
threshold alone (P(ratio > ``inclusion_contrast``) over the area). Its confidence is the region's
largest P(ratio > ``candidate_contrast``). A region whose fitted centre lies off the top is the edge's
reading, not an inclusion, and is left out.
"""
from __future__ import annotations

import dataclasses

import numba
import numpy as np
from scipy import ndimage, special
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern
from threadpoolctl import threadpool_limits

from palpation_ros.examination.config import ExaminationConfig, StiffnessMapConfig
from palpation_ros.examination.grid import TopGrid
from palpation_ros.examination.inclusion_map import steady_presses, taxel_depths_m
from palpation_ros.examination.inclusion_model import InclusionFit, InclusionProfiles, fit_inclusion
from palpation_ros.examination.record import TactileRecord
from palpation_ros.phantoms.contact import Pad, neo_hookean_pressure
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sensors.tactile import TactileConfig, TactileSkin

# contact.py's pressure as a ufunc (the same function, compiled elementwise).
_unit_pressure = numba.vectorize(["float64(float64, float64, float64)"], cache=True)(neo_hookean_pressure)
GAIN_CLIP = 0.1          # log ratio: a reading moves a taxel's gain as if it read at most 10 % off
MIN_GAIN_TAXELS = 8      # a reading with fewer valid taxels has no median to compare them with
BACKGROUND_STEP = 0.001   # log modulus: the background the fits see moves in steps of 0.1 %
SUMS = ("force", "unit", "unit_squared", "unit_x", "unit_y", "unit_depth")


@dataclasses.dataclass(frozen=True)
class MapInclusion:
    xy_m: np.ndarray            # centre, phantom frame
    confidence: float           # the region's largest P(ratio > candidate_contrast)
    peak_ratio: float           # largest posterior-mean modulus ratio in the region
    area_m2: float              # of the region
    fit: InclusionFit | None    # diameter and depth; None when the cells around it could not constrain them

    def as_dict(self) -> dict:
        """For JSON: metres, without the fit's values (None) when there is no fit or a value is not finite."""
        fit = self.fit

        def value(name):
            number = getattr(fit, name) if fit is not None else None
            return float(number) if number is not None and np.isfinite(number) else None

        return {"x": float(self.xy_m[0]), "y": float(self.xy_m[1]), "confidence": self.confidence,
                "peak_ratio": self.peak_ratio, "area_m2": self.area_m2, "diameter_m": value("diameter_m"),
                "depth_m": value("depth_m"), "cover_m": value("cover_m"), "diameter_std_m": value("diameter_std_m"),
                "cover_std_m": value("cover_std_m"), "fit_rms": value("rms"),
                "fit_explained": value("explained")}


@dataclasses.dataclass(frozen=True)
class MapSnapshot:
    """The map at one moment; grids are ``grid.shape``, NaN off the top surface."""

    grid: TopGrid
    log_ratio_mean: np.ndarray       # posterior mean of log(modulus / background)
    log_ratio_std: np.ndarray        # its posterior standard deviation (the prior's where nothing was felt)
    inclusion_probability: np.ndarray  # P(ratio > inclusion_contrast)
    observed: np.ndarray             # bool: cells with readings
    background_modulus_pa: float     # the median cell's apparent modulus (NaN before any reading)
    readings: int                    # readings that entered the map
    inclusions: list[MapInclusion]


class StiffnessMap:
    """The map of one phantom (module docstring). ``add`` readings in any batches, ``snapshot()`` when
    wanted (it refits what changed, ``update()``); the same readings in the same order give the same map."""

    def __init__(self, phantom: Phantom, pad: Pad, tactile: TactileConfig, examination: ExaminationConfig,
                 config: StiffnessMapConfig):
        self.phantom, self.pad, self.examination, self.config = phantom, pad, examination, config
        self.grid = TopGrid(phantom, config.resolution_m)
        self.on_top = self.grid.cell_area_m2 > 0
        cells = int(np.prod(self.grid.shape))
        self.sums = {name: np.zeros(cells) for name in SUMS}
        taxels = len(pad.taxel_xy)
        self.gain_log = np.zeros(taxels)     # per taxel, Σ force · log ratio to the pad's median (``_gains``)
        self.gain_weight = np.zeros(taxels)  # Σ force
        self.readings = 0
        tiles = -(-np.asarray(self.grid.shape) // config.tile_cells)
        self.dirty = np.zeros(tiles, dtype=bool)
        self.tile_mean = np.zeros((cells, 2))                   # posterior means of [y, 1]
        self.tile_std = np.full(cells, config.prior_std)
        self.kernel = ConstantKernel(config.prior_std ** 2, "fixed") * Matern(config.length_scale_m, "fixed", nu=2.5)
        gx, gy = np.meshgrid(self.grid.x_m, self.grid.y_m, indexing="ij")
        self.centres = np.c_[gx.ravel(), gy.ravel()]
        half_pitch = pad.config.taxel_pitch_m / 2
        self.corners = np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]]) * half_pitch
        self.receptive = TactileSkin(pad, tactile).weights * pad.sample_area_m2     # (taxels, samples) m²
        self.profiles = InclusionProfiles(phantom, pad, tactile, config.fit_window_m)
        self._fits: dict[bytes, InclusionFit | None] = {}

    # -- readings ----------------------------------------------------------------------------------
    def add_record(self, record: TactileRecord) -> int:
        """All of a record's readings (world poses, as a bag holds them); returns how many entered."""
        position, rotation, velocity = record.pad_in(self.phantom)
        return self.add(record.normal_n, position, rotation, velocity)

    def add(self, normal_n: np.ndarray, position_m: np.ndarray, rotation: np.ndarray,
            velocity_m_s: np.ndarray) -> int:
        """Readings (N, taxels) N with phantom-frame pad positions (N, 3), rotations (N, 3, 3) and
        velocities (N, 3); one reading may come without its leading axis. Returns how many entered."""
        normal_n, position_m = np.atleast_2d(normal_n), np.atleast_2d(position_m)
        rotation, velocity_m_s = np.reshape(rotation, (-1, 3, 3)), np.atleast_2d(velocity_m_s)
        taxels = len(self.pad.taxel_xy)
        if normal_n.shape[1:] != (taxels,) or not (len(normal_n) == len(position_m) == len(rotation)
                                                  == len(velocity_m_s)):
            raise ValueError(f"stiffness map: expected readings (N, {taxels}) with N poses, got forces "
                             f"{normal_n.shape}, positions {position_m.shape}, rotations {np.shape(rotation)}, "
                             f"velocities {velocity_m_s.shape}")
        pressed = steady_presses(self.phantom, position_m, velocity_m_s, normal_n, self.examination)
        if not pressed.any():
            return 0
        normal_n, position_m, rotation = normal_n[pressed], position_m[pressed], rotation[pressed]
        depth = taxel_depths_m(self.grid, self.phantom, self.pad, position_m, rotation)     # (n, T)
        centres = self.grid.taxel_points(self.pad, position_m, rotation)[..., :2]           # (n, T, 2)
        corners = centres[:, :, None, :] + self.corners @ rotation[:, None, :2, :2].transpose(0, 1, 3, 2)
        valid = self.phantom.on_top(corners).all(axis=2) & (depth >= self.config.min_indentation_m)
        expected = self._unit_readings(position_m, rotation)
        force = np.where(valid, normal_n, 0.0)
        unit = np.where(valid, expected, 0.0)
        gains = self._gains(force, unit, valid)
        cells = self.grid.cell_of(centres)
        valid &= cells >= 0
        if not valid.any():
            return int(pressed.sum())
        cell, unit_v = cells[valid], unit[valid]
        values = {"force": force[valid] / gains[valid], "unit": unit_v, "unit_squared": unit_v ** 2,
                  "unit_x": unit_v * centres[..., 0][valid], "unit_y": unit_v * centres[..., 1][valid],
                  "unit_depth": unit_v * depth[valid]}
        for name, value in values.items():
            np.add.at(self.sums[name], cell, value)     # unbuffered, in order: the same as one at a time
        self._mark_dirty(np.unique(cell))
        self.readings += int(pressed.sum())
        return int(pressed.sum())

    def _gains(self, force: np.ndarray, unit: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """(n, taxels) each taxel's flat-field gain at each reading, from the readings up to and including it.

        A taxel's gain is the force-weighted mean of its log ratio to the pad's median taxel in the same
        reading (over the unit-modulus prediction), clipped to ±``GAIN_CLIP``: an inclusion under a few
        taxels, or a first press on one, moves no gain by more than that (a plain Σ F / Σ predicted
        made every taxel off the inclusion of a first press read 1.2×). ``gain_prior_n`` of force at
        ratio 1 starts each sum, so a taxel's first shallow readings do not set its gain. Summed in
        reading order, one by one or in a batch the same additions."""
        ratio = np.where(valid, force / np.where(valid, unit, 1.0), np.nan)
        enough = valid.sum(axis=1) >= MIN_GAIN_TAXELS
        median = np.full((len(force), 1), np.nan)
        if enough.any():
            median[enough, 0] = np.nanmedian(ratio[enough], axis=1)
        usable = valid & enough[:, None] & (force > 0)
        log_ratio = np.clip(np.log(np.where(usable, ratio / np.where(usable, median, 1.0), 1.0)), -GAIN_CLIP, GAIN_CLIP)
        weight = np.where(usable, force, 0.0)
        cum_log = np.cumsum(np.vstack([self.gain_log, weight * log_ratio]), axis=0)[1:]
        cum_weight = np.cumsum(np.vstack([self.gain_weight, weight]), axis=0)[1:]
        self.gain_log, self.gain_weight = cum_log[-1].copy(), cum_weight[-1].copy()
        return np.exp(cum_log / (cum_weight + self.config.gain_prior_n))

    def _unit_readings(self, position_m: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """(n, taxels) the normal force (N) each taxel would read at these poses on inclusion-free silicone
        of unit modulus: each pad sample's neo-Hookean pressure at its own indentation and the
        silicone's thickness under it, through the skin's receptive fields."""
        samples = position_m[:, None, :] + self.pad.sample_points @ rotation.transpose(0, 2, 1)   # (n, S, 3)
        fields = self.phantom.sample_fields(samples[..., :2].reshape(-1, 2))
        surface = fields[0].reshape(samples.shape[:2])
        depth = np.clip((surface - samples[..., 2]) * fields[3].reshape(samples.shape[:2]), 0.0, None)
        return _unit_pressure(depth, 1.0 / 3.0, np.maximum(surface, 1e-6)) @ self.receptive.T

    def _mark_dirty(self, cells: np.ndarray) -> None:
        tile, margin = self.config.tile_cells, self.config.margin_cells
        i, j = np.divmod(cells, self.grid.shape[1])
        last = np.asarray(self.dirty.shape) - 1
        for a0, a1, b0, b1 in zip(np.clip((i - margin) // tile, 0, last[0]), np.clip((i + margin) // tile, 0, last[0]),
                                  np.clip((j - margin) // tile, 0, last[1]), np.clip((j + margin) // tile, 0, last[1])):
            self.dirty[a0:a1 + 1, b0:b1 + 1] = True

    # -- the process -------------------------------------------------------------------------------
    def _observations(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Cells with readings: flat indices, mean positions (n, 2), log apparent moduli, noise variances."""
        seen = np.flatnonzero(self.sums["unit"] > 0)
        unit = self.sums["unit"][seen]
        xy = np.c_[self.sums["unit_x"][seen], self.sums["unit_y"][seen]] / unit[:, None]
        y = np.log(self.sums["force"][seen] / unit)
        variance = (self.config.reading_noise ** 2 * self.sums["unit_squared"][seen] / unit ** 2
                    + self.config.cell_noise ** 2)
        return seen, xy, y, variance

    def update(self) -> int:
        """Refit the tiles whose cells (or margins) got readings since the last update; returns how many."""
        todo = np.argwhere(self.dirty)
        if not len(todo):
            return 0
        seen, xy, y, variance = self._observations()
        observed = np.zeros(len(self.centres), dtype=bool)
        observed[seen] = True
        position = np.full(len(self.centres), -1)
        position[seen] = np.arange(len(seen))
        index = np.arange(len(self.centres)).reshape(self.grid.shape)
        # One BLAS thread: a tile's fit factors at most (tile + 2 margin)² = 256 cells, where OpenBLAS's
        # threads only wait for each other; on a loaded 2-core machine a live run's refits took 74 s
        # of CPU with its 2 threads and 2.5 s with one (the same map).
        with threadpool_limits(limits=1, user_api="blas"):
            self._fit_tiles(todo, index, observed, position, xy, y, variance)
        self.dirty[:] = False
        return len(todo)

    def _fit_tiles(self, todo, index, observed, position, xy, y, variance) -> None:
        tile, margin = self.config.tile_cells, self.config.margin_cells
        for ti, tj in todo:
            own = index[ti * tile:(ti + 1) * tile, tj * tile:(tj + 1) * tile].ravel()
            near = index[max(ti * tile - margin, 0):(ti + 1) * tile + margin,
                         max(tj * tile - margin, 0):(tj + 1) * tile + margin].ravel()
            data = position[near[observed[near]]]
            if not len(data):   # readings whose unit-modulus force was 0: nothing to fit, the prior stays
                continue
            process = GaussianProcessRegressor(self.kernel, alpha=variance[data], optimizer=None, copy_X_train=False)
            process.fit(xy[data], np.c_[y[data], np.ones(len(data))])
            mean, std = process.predict(self.centres[own], return_std=True)
            self.tile_mean[own] = mean
            self.tile_std[own] = std[:, 0] if std.ndim > 1 else std

    def snapshot(self) -> MapSnapshot:
        """The map now (``update()`` first), with its inclusions and their fits."""
        self.update()
        seen, xy, y, variance = self._observations()
        background = float(np.median(y)) if len(y) else 0.0
        shape = self.grid.shape
        off = ~self.on_top
        mean = (self.tile_mean[:, 0] - background * self.tile_mean[:, 1]).reshape(shape)
        std = self.tile_std.reshape(shape).copy()
        spread = np.maximum(std, 1e-12)
        probability = special.ndtr((mean - np.log(self.config.inclusion_contrast)) / spread)
        candidate = special.ndtr((mean - np.log(self.config.candidate_contrast)) / spread)
        for grid in (mean, std, probability, candidate):
            grid[off] = np.nan
        observed = np.zeros(len(self.centres), dtype=bool)
        observed[seen] = True
        # The fits take the background rounded (0.1 %), so that a fit is redone only when its own cells change.
        fit_background = np.round(background / BACKGROUND_STEP) * BACKGROUND_STEP
        inclusions = self._inclusions(mean, probability, candidate, xy, y - fit_background, variance, seen)
        return MapSnapshot(self.grid, mean, std, probability, observed.reshape(shape),
                           float(np.exp(background)) if len(y) else float("nan"), self.readings, inclusions)

    # -- inclusions --------------------------------------------------------------------------------
    def _inclusions(self, mean, probability, candidate, xy, log_ratio, variance, seen) -> list[MapInclusion]:
        """The candidate regions (P(ratio > candidate_contrast)) the fitted sphere explains (module docstring)."""
        likely = self.config.detection_probability
        min_area = self.examination.min_inclusion_area_m2
        labels, count = ndimage.label(np.nan_to_num(candidate) >= likely)
        cores, _ = ndimage.label(np.nan_to_num(probability) >= likely)
        found, fits = [], {}
        for region in self._candidates(labels, count, cores, min_area):
            area = float(self.grid.cell_area_m2[region].sum())
            inside = region.ravel()[seen]
            if inside.any():   # the fit starts from the stiffest cell felt in the region
                start = xy[inside][np.argmax(log_ratio[inside])]
            else:
                weight = candidate[region]
                start = (self.centres[region.ravel()] * weight[:, None]).sum(axis=0) / weight.sum()
            fit = self._fit(start, xy, log_ratio, variance, seen, fits)
            if fit is not None and fit.explained < self.config.min_explained:
                continue    # not a sphere's bump (on the tuning seeds: block edges, at most half explained)
            if fit is None and self.grid.cell_area_m2[region & (probability >= likely)].sum() < min_area:
                continue    # nothing to test it by, and under the threshold
            centre = fit.xy_m if fit is not None else start
            if not self.phantom.on_top(centre[None])[0]:
                # A region at the top's edge whose best sphere lies beyond it: the edge's reading, not an
                # inclusion (what the tuning seeds' false ones were, 2-3 mm past a block's edge).
                continue
            found.append(MapInclusion(centre, float(candidate[region].max()), float(np.exp(mean[region].max())),
                                      area, fit))
        self._fits = fits   # the fits of this snapshot: a region whose cells did not change is not refitted
        return sorted(found, key=lambda inc: -inc.confidence)

    def _candidates(self, labels, count, cores, min_area):
        """Each candidate region (``labels``) of at least ``min_area``, or, where it holds two or more regions
        over the threshold (``cores``) of that area, each of those: two inclusions whose skirts join over
        the candidate level (generator seed 15's phantom 4: 13 and 12 mm spheres 32 mm apart) are two."""
        area = self.grid.cell_area_m2
        for label in range(1, count + 1):
            region = labels == label
            if area[region].sum() < min_area:
                continue
            inner = [cores == core for core in np.unique(cores[region]) if core]
            inner = [core for core in inner if area[core].sum() >= min_area]
            yield from inner if len(inner) > 1 else [region]

    def _fit(self, start, xy, log_ratio, variance, seen, fits) -> InclusionFit | None:
        """The size/depth fit of the cells within ``fit_window_m`` of ``start`` (cached on exactly those cells'
        values: it depends on nothing else)."""
        near = np.hypot(*(xy - start).T) <= self.config.fit_window_m
        if not near.any():
            return None
        indentation = float(np.median(self.sums["unit_depth"][seen[near]] / self.sums["unit"][seen[near]]))
        thickness = float(self.phantom.sample_fields(start[None])[0, 0])
        key = b"".join(np.ascontiguousarray(a).tobytes() for a in (xy[near], log_ratio[near], variance[near], start))
        if key not in self._fits:
            self._fits[key] = fit_inclusion(self.profiles, xy[near], log_ratio[near], variance[near], start,
                                            thickness, indentation, self.config.diameter_range_m,
                                            self.config.max_cover_m)
        fits[key] = self._fits[key]
        return fits[key]
