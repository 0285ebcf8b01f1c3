"""The Gaussian-process stiffness map (``examination/stiffness_map.py``) on real lockstep-rig palpations:
the follower replaying a raster of strokes (``sim/replay.py``: PyBullet, pinocchio, the phantom's contact
and the skin, stepped together) over a block with one inclusion, and over the same block without it.

The map must be the same whether fed the run's readings at once (``palpation examine``) or one by one
with updates between them (a live node), find the inclusion within 3 mm with its diameter and depth,
and find nothing on the inclusion-free block.
"""
from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from palpation_ros.config import node_params, read_params_file
from palpation_ros.examination.config import ExaminationConfig, StiffnessMapConfig
from palpation_ros.examination.inclusion_model import InclusionProfiles, fit_inclusion
from palpation_ros.examination.stiffness_map import StiffnessMap
from palpation_ros.phantoms.contact import Pad, PadConfig
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sensors.tactile import TactileConfig
from palpation_ros.sim.replay import ReplayRig

PERIOD_S = 0.05
STROKE_X_M = (-0.0141, -0.0047, 0.0047, 0.0141)   # pad centres one pad-half (two taxel rows) apart
STROKE_Y_M = (-0.02, 0.02)
INCLUSION = {"label": "10mm", "center_xy_m": [0.0033, -0.0041], "depth_m": 0.010, "diameter_m": 0.010}
# Measured on this run (2026-12-23): centre 0.4 mm, diameter −0.1 mm, depth +0.1 mm off; the margins
# leave room for the skin's noise seed and the platform's floating point, not for a different method.
CENTRE_TOLERANCE_M = 0.003        # the target
DIAMETER_TOLERANCE_M = 0.0015
DEPTH_TOLERANCE_M = 0.0015


def block(inclusions: list[dict]) -> Phantom:
    """A 70 mm square block of 50 kPa gel, 30 mm thick, at the ready pad (as the generated phantoms are)."""
    return Phantom("raster_block", {
        "pose": {"position_m": [0.5, 0.0, 0.0], "yaw_rad": 0.0},
        "shape": {"kind": "block", "size_m": [0.07, 0.07], "thickness_m": 0.03},
        "layers": [{"thickness_m": 0.03, "youngs_modulus_pa": 50000.0}], "inclusions": inclusions})


def raster_path(phantom: Phantom, depth_m: float = 0.002) -> np.ndarray:
    """Phantom-frame points: for each stroke, down onto the surface in 1 s, 40 mm along y at 1 cm/s,
    up in 1 s; the replay's surface following regulates the pressing force."""
    top = float(phantom.height.max())
    above, pressed = top + 0.008, top - depth_m
    parts = []
    for x in STROKE_X_M:
        (y0, y1) = STROKE_Y_M
        parts += [np.linspace([x, y0, above], [x, y0, pressed], 20),
                  np.linspace([x, y0, pressed], [x, y1, pressed], int(round((y1 - y0) / 0.01 / PERIOD_S))),
                  np.linspace([x, y1, pressed], [x, y1, above], 20)]
    return np.vstack(parts)


def palpate(inclusions: list[dict]):
    """The raster on ``block(inclusions)``: its record and the rig's pad."""
    phantom = block(inclusions)
    rig = ReplayRig(phantom, overrides={"replay_follow_surface": True})
    try:
        run = rig.run(raster_path(phantom), PERIOD_S)
    finally:
        rig.close()
    assert run.state == "done", run.reason
    return run.record, rig.pad


def teleop_pad() -> Pad:
    """The pad the rig builds, from config/teleop.yaml."""
    return Pad(PadConfig.from_params(node_params(read_params_file(), "/**")))


def new_map(phantom, pad, **overrides) -> StiffnessMap:
    tactile = TactileConfig.from_params(node_params(read_params_file(), "tactile_sensor"))
    return StiffnessMap(phantom, pad, tactile, ExaminationConfig.load(), StiffnessMapConfig.load(**overrides))


@pytest.fixture(scope="module")
def runs():
    """The block with the inclusion and the block without, palpated side by side in two processes (the
    rig is one core; the suite leaves the second idle): name -> (phantom, record, pad)."""
    blocks = {"lump": [INCLUSION], "free": []}
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        palpated = {name: pool.submit(palpate, inclusions) for name, inclusions in blocks.items()}
        return {name: (block(blocks[name]), *palpated[name].result()) for name in blocks}


@pytest.fixture(scope="module")
def lump_run(runs):
    return runs["lump"]


@pytest.fixture(scope="module")
def free_run(runs):
    return runs["free"]


def test_the_map_is_the_same_fed_at_once_or_one_reading_at_a_time(lump_run):
    phantom, record, pad = lump_run
    at_once = new_map(phantom, pad)
    entered = at_once.add_record(record)
    whole = at_once.snapshot()
    live = new_map(phantom, pad)
    position, rotation, velocity = record.pad_in(phantom)
    refits = 0
    for i in range(len(record.time_s)):
        live.add(record.normal_n[i], position[i], rotation[i], velocity[i])
        if i % 20 == 19:          # the live node updates at 5 Hz, every 20 readings of the 100 Hz skin
            refits += live.update()
    assert refits > 0
    step = live.snapshot()
    assert step.readings == whole.readings == entered > 1000
    for name in ("log_ratio_mean", "log_ratio_std", "inclusion_probability"):
        np.testing.assert_allclose(getattr(step, name), getattr(whole, name), rtol=1e-9, atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(step.observed, whole.observed)
    assert step.background_modulus_pa == pytest.approx(whole.background_modulus_pa, rel=1e-12)
    assert len(step.inclusions) == len(whole.inclusions) == 1
    a, b = step.inclusions[0], whole.inclusions[0]
    np.testing.assert_allclose(a.xy_m, b.xy_m, atol=1e-7)
    assert (a.fit.diameter_m, a.fit.cover_m) == pytest.approx((b.fit.diameter_m, b.fit.cover_m), abs=1e-7)


def test_the_map_finds_the_inclusion_with_its_diameter_and_depth(lump_run):
    phantom, record, pad = lump_run
    stiffness = new_map(phantom, pad)
    stiffness.add_record(record)
    snapshot = stiffness.snapshot()
    truth = phantom.inclusions[0]
    assert len(snapshot.inclusions) == 1, [inc.as_dict() for inc in snapshot.inclusions]
    found = snapshot.inclusions[0]
    error = float(np.linalg.norm(found.xy_m - truth.center_m[:2]))
    print(f"centre {1e3 * error:.2f} mm off; diameter {1e3 * found.fit.diameter_m:.2f} mm (true "
          f"{1e3 * truth.diameter_m:.1f}), depth {1e3 * found.fit.depth_m:.2f} mm (true {1e3 * truth.depth_m:.1f}); "
          f"confidence {found.confidence:.3f}; background {snapshot.background_modulus_pa:.0f} Pa")
    assert error < CENTRE_TOLERANCE_M
    assert abs(found.fit.diameter_m - truth.diameter_m) < DIAMETER_TOLERANCE_M
    assert abs(found.fit.depth_m - truth.depth_m) < DEPTH_TOLERANCE_M
    assert found.confidence > 0.99
    # The apparent modulus is the gel's (the neo-Hookean column inverted), not a stiffness per metre.
    assert snapshot.background_modulus_pa == pytest.approx(50000.0, rel=0.05)
    # Where nothing was felt the map stays at its prior: ratio 1, the prior's spread, undecided.
    unfelt = np.isfinite(snapshot.log_ratio_std) & (snapshot.log_ratio_std > 0.999 * stiffness.config.prior_std)
    assert unfelt.any()
    np.testing.assert_allclose(snapshot.log_ratio_mean[unfelt], 0.0, atol=0.01)
    assert np.all(snapshot.inclusion_probability[unfelt] < stiffness.config.detection_probability)


def test_an_inclusion_free_block_shows_none(free_run):
    phantom, record, pad = free_run
    stiffness = new_map(phantom, pad)
    stiffness.add_record(record)
    snapshot = stiffness.snapshot()
    assert snapshot.inclusions == []
    felt = snapshot.observed & np.isfinite(snapshot.inclusion_probability)
    assert felt.sum() > 200
    # Measured: P ≤ 0.23 wherever the pad pressed (the threshold is 1.2x), the mean ratio 0.97-1.02
    # (the prior's own P is 0.36); an inclusion takes P ≥ 0.5 (detection_probability).
    assert snapshot.inclusion_probability[felt].max() < 0.35
    assert np.all(np.abs(snapshot.log_ratio_mean[felt]) < np.log(1.1))


def test_the_region_test_takes_a_small_deep_spheres_bump_and_not_a_ridge_or_a_blob():
    """The fit's explained share (``min_explained``) on map cells made from the forward model plus the
    map's per-cell noise: a 5 mm sphere under 9.5 mm, whose peak (1.18x) the 1.2 threshold misses, is
    explained; an edge's band of 1.15x and a single 1.4x cell are not."""
    config = StiffnessMapConfig.load()
    tactile = TactileConfig.from_params(node_params(read_params_file(), "tactile_sensor"))
    profiles = InclusionProfiles(block([]), teleop_pad(), tactile, config.fit_window_m)
    lattice = np.arange(-0.014, 0.0141, config.resolution_m)
    xy = np.array([(x, y) for x in lattice for y in lattice])
    xy = xy[np.hypot(*xy.T) <= config.fit_window_m]
    variance = np.full(len(xy), config.cell_noise ** 2)
    noise = np.random.default_rng(0).normal(0.0, config.cell_noise, len(xy))
    thickness, indentation = 0.03, 0.0014

    def explained(log_ratio):
        fit = fit_inclusion(profiles, xy, log_ratio + noise, variance, np.zeros(2), thickness, indentation,
                            config.diameter_range_m, config.max_cover_m)
        return fit.explained

    bump = profiles.log_ratio(xy - [0.001, -0.0005], 0.005, 0.0095, thickness, indentation)
    assert 1.1 < np.exp(bump.max()) < config.inclusion_contrast
    ridge = np.where(np.abs(xy[:, 0] - 0.006) <= 0.0025, np.log(1.15), 0.0)
    blob = np.where(np.hypot(*(xy - 0.002).T) < 1e-4, np.log(1.4), 0.0)
    # Measured: 0.85 for the bump (fitted 4.9 mm under 9.0), 0.35 for the ridge, 0.01 for the blob.
    assert explained(bump) >= config.min_explained
    assert explained(ridge) < config.min_explained - 0.2
    assert explained(blob) < config.min_explained - 0.2


def test_an_empty_map_is_its_prior_and_bad_readings_are_named():
    phantom = block([])
    stiffness = new_map(phantom, teleop_pad())
    snapshot = stiffness.snapshot()
    assert snapshot.readings == 0 and snapshot.inclusions == [] and not snapshot.observed.any()
    top = np.isfinite(snapshot.log_ratio_std)
    np.testing.assert_allclose(snapshot.log_ratio_std[top], stiffness.config.prior_std)
    np.testing.assert_allclose(snapshot.log_ratio_mean[top], 0.0)
    with pytest.raises(ValueError, match=r"expected readings \(N, 24\) with N poses, got forces \(1, 6\)"):
        stiffness.add(np.zeros(6), np.zeros(3), np.eye(3), np.zeros(3))


def test_a_bad_map_setting_is_named():
    with pytest.raises(ValueError, match="detection_probability must be in"):
        StiffnessMapConfig(detection_probability=1.5)
    with pytest.raises(ValueError, match="candidate_contrast must be in"):
        StiffnessMapConfig(candidate_contrast=1.3)
    with pytest.raises(ValueError, match="min_explained must be in"):
        StiffnessMapConfig(min_explained=1.0)
    with pytest.raises(ValueError, match="stiffness_map parameters: .*length_scale_m"):
        StiffnessMapConfig.load(length_scale_m=-0.001)
