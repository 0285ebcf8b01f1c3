"""The learned path on a phantom it was never shown: the shipped block-trained model replayed on breast_dome.

The path is carried over surface-relatively (``learning/surface.py``), the follower presses along
the dome's normal at the demonstrations' force (``control/path_tracking.py``, surface following) and
``palpation examine``'s analysis reads the run (``examination/report.examine_record``). The replay is
the lockstep one (``sim/replay.py``: the real follower in PyBullet, the phantom's contact and the
skin, stepped together), from the first window of a fresh demonstration (a seed the model never saw)
recorded on the lockstep teleoperation rig.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from palpation_ros.control.modes import requested_path
from palpation_ros.control.path_tracking import PathReplay, ReplayConfig, TimedPath
from palpation_ros.examination.config import ExaminationConfig
from palpation_ros.examination.grid import TopGrid
from palpation_ros.examination.report import examine_record
from palpation_ros.learning.dataset import demonstration_bags, read_demonstration
from palpation_ros.learning.path import load_model_file, model_phantom
from palpation_ros.learning.surface import carry_path, onto_surface, pad_centre_extent_m, to_surface
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.sim.replay import ReplayRig
from palpation_ros.topics import PHANTOM_FRAME

from conftest import DEMO_SEED

ROOT = Path(__file__).resolve().parents[1]
PAD_M = np.array([0.0188, 0.0282])  # 4 × 6 taxels at 4.7 mm (config/teleop.yaml)
DOWN = np.diag([1.0, -1.0, -1.0])   # the pad pressing straight down


def test_surface_coordinates_carry_a_path_from_the_block_onto_the_dome():
    block, dome = Phantom.load("silicone_block"), Phantom.load("breast_dome")
    np.testing.assert_allclose(dome.top_half_extent_m, [0.085, 0.085])
    path = np.array([[0.0, 0.0, 0.017], [0.05, -0.04, 0.02], [-0.06, 0.06, 0.04]])  # 3 mm in, on, 20 mm over
    uvd = to_surface(block, PAD_M, path)
    np.testing.assert_allclose(uvd[:, 2], [-0.003, 0.0, 0.02], atol=1e-12)
    np.testing.assert_allclose(onto_surface(block, PAD_M, uvd), path, atol=1e-12)  # exact on a flat face
    on_dome = carry_path(path, block, dome, PAD_M)
    fields = dome.sample_fields(on_dome[:, :2])
    # The height over the dome's surface is kept along its normal, and the position is scaled to its cap.
    np.testing.assert_allclose((on_dome[:, 2] - fields[0]) * fields[3], uvd[:, 2], atol=2e-4)
    edge = onto_surface(dome, PAD_M, [[1.0, 0.0, 0.0]])[0]
    assert edge[0] + PAD_M[0] / 2 == pytest.approx(0.085, abs=1e-3), "u = 1 puts the pad's edge on the cap's rim"
    assert on_dome[0, 2] == pytest.approx(dome.height.max() - 0.003, abs=1e-4)
    with pytest.raises(ValueError, match="smaller than the pad"):
        pad_centre_extent_m(block, [0.2, 0.2])


def test_surface_following_tilts_the_pad_to_the_normal_and_regulates_the_pressing_force():
    dome = Phantom.load("breast_dome")
    config = ReplayConfig(replay_follow_surface=True)
    slope = onto_surface(dome, PAD_M, [[0.5, 0.0, -0.002], [0.5, 0.0, 0.02]])  # on the dome's flank
    path = requested_path(PHANTOM_FRAME, slope, np.zeros((2, 4)), None, 0.0, 0.0, config, dome, DOWN)
    normal = dome.sample_fields(slope[:1, :2])[1:4, 0]
    assert normal[2] < 0.95, "the flank is sloped"
    np.testing.assert_allclose(path.rotations[0][:, 2], -normal, atol=1e-4)  # pad z into the surface
    assert path.pressing.tolist() == [True, False]
    pressing = TimedPath(np.array([0.0, 10.0]), np.zeros((2, 3)), np.stack([DOWN] * 2), np.array([True, True]))
    replay = PathReplay(pressing, config, np.zeros(3), DOWN, now_s=-1.0)
    for tick in range(2000):  # 2 s at no force: deeper along the pad's z, up to the bound
        target = replay.target(tick * 0.001, 0.0, 0.001)
    assert target.position_m[2] == pytest.approx(-config.replay_force_max_offset_m)
    for tick in range(2000, 2100):  # at the target force the depth holds
        held = replay.target(tick * 0.001, config.replay_force_target_n, 0.001)
    assert held.position_m[2] == pytest.approx(target.position_m[2])
    off = ReplayConfig()  # without surface following the path is executed as given
    assert not off.replay_follow_surface
    plain = PathReplay(pressing, off, np.zeros(3), DOWN, now_s=-1.0)
    assert plain.target(1.0, 0.0, 0.001).position_m[2] == 0.0


def test_top_surface_area_counts_the_dome_cap_at_its_true_size():
    dome, block = Phantom.load("breast_dome"), Phantom.load("silicone_block")
    cap = TopGrid(dome, 0.001)
    assert np.pi * 0.085 ** 2 < cap.area_m2 < 1.2 * np.pi * 0.085 ** 2  # the cap, slopes stretched, not the base
    assert TopGrid(block, 0.001).area_m2 == pytest.approx(0.15 * 0.15)


@pytest.fixture(scope="module")
def first_window(demos):
    """A fresh demonstration's start on the block: tests/conftest.py's first (seed 100; the shipped model
    saw seeds 0-30)."""
    bag = demonstration_bags(demos)[0]
    assert bag.name == f"demo_{DEMO_SEED:03d}"
    return read_demonstration(bag)


def test_the_block_trained_path_palpates_the_dome_finds_both_inclusions_and_stays_under_15_n(first_window):
    models, blob = load_model_file(ROOT / "models" / "path_tcn.pt")
    model = models["tcn"]
    assert model_phantom(blob) == "silicone_block" and first_window.phantom == "silicone_block"
    dome = Phantom.load("breast_dome")
    rig = ReplayRig(dome, overrides={"replay_follow_surface": True})
    try:
        path = carry_path(model.rollout(first_window.xyz_m[:model.window], int(blob["path_points"])),
                          Phantom.load("silicone_block"), dome, rig.pad.size_m)
        run = rig.run(path, model.period_s)
        examination = examine_record(run.record, dome, rig.pad, ExaminationConfig.load())
    finally:
        rig.close()
    pressing = run.force_n[run.pressing & (run.force_n > 0.5)]
    found = np.array([inc.xy_m for inc in examination.map.inclusions]).reshape(-1, 2)
    errors = examination.true_inclusion_errors_m()
    print(f"dome replay: {run.state}, max force {run.max_force_n:.2f} N, pressing force median "
          f"{np.median(pressing):.2f} N; coverage {examination.coverage:.1%}; found {len(found)}, "
          f"errors {[round(1e3 * e, 1) for e in errors if e is not None]} mm")
    assert run.state == "done", run.reason
    assert run.max_force_n < 15.0 and run.force_n.max() < 15.0
    assert abs(np.median(pressing) - rig.config.replay_force_target_n) < 0.5, "held at the demonstrations' force"
    assert examination.coverage >= 0.85
    assert len(found) == len(dome.inclusions) == 2, found  # both, and nothing at the inclusion-free sites
    assert all(e is not None and e < 0.005 for e in errors)
    for site in dome.sites:
        if not site.has_inclusion:
            assert np.linalg.norm(found - site.xy_m, axis=1).min() > 0.02
