"""The examiner (issue 25) on generated phantoms of seed 0 (the tuning seeds), in the lockstep replay rig:
the surface it plans on, taken from the wrist camera's cloud, against the phantom's definition; the
grid's spacing; the adaptive examination finding a phantom's inclusions within the issue's targets,
and reporting none on a phantom that has none.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from palpation_ros.examiner.bench import parse_strategies, phantom_files
from palpation_ros.examiner.config import ExaminerConfig
from palpation_ros.examiner.examiner import Examiner
from palpation_ros.examiner.planning import grid_presses, line_axis
from palpation_ros.examiner.scoring import Score, TrueInclusion, detection_limit, score_report
from palpation_ros.phantoms.generate import GeneratorConfig, generate_definition
from palpation_ros.phantoms.phantom import Phantom

GENERATOR = GeneratorConfig()


def generated(seed: int, index: int) -> Phantom:
    return Phantom(f"gen_s{seed}_{index:03d}", generate_definition(seed, index, GENERATOR))


@pytest.fixture(scope="module")
def surveyed():
    """Seed 0's phantoms 0 (a block with two inclusions) and 2 (a dome), each as the camera saw it."""
    surfaces = {}
    for index in (0, 2):
        phantom = generated(0, index)
        with Examiner(phantom, ExaminerConfig.load()) as examiner:
            surfaces[phantom.kind] = (phantom, examiner.survey(), examiner.pad)
    return surfaces


def test_the_surface_from_the_cloud_is_the_definitions(surveyed):
    for kind, (phantom, surface, _) in surveyed.items():
        gx, gy = np.meshgrid(surface.grid_x, surface.grid_y, indexing="ij")
        xy = np.c_[gx.ravel(), gy.ravel()]
        top = phantom.on_top(xy)
        # The top a voxel and a half in from its edge, where the cloud has points on every side.
        inner = top & phantom.on_top(xy + [0.003, 0.0]) & phantom.on_top(xy - [0.003, 0.0]) \
            & phantom.on_top(xy + [0.0, 0.003]) & phantom.on_top(xy - [0.0, 0.003])
        error = np.abs(surface.sample_fields(xy[inner])[0] - phantom.sample_fields(xy[inner])[0])
        normals = np.einsum("ij,ij->j", surface.sample_fields(xy[inner])[1:4], phantom.sample_fields(xy[inner])[1:4])
        mine = surface.on_top(xy).reshape(gx.shape)
        top = top.reshape(gx.shape)
        print(f"{phantom.name} ({kind}): height error p50 {1e3 * np.median(error):.3f} mm, max "
              f"{1e3 * error.max():.3f} mm; normal {np.degrees(np.arccos(normals.min())):.1f}° at worst; top "
              f"{mine.sum()} cells of the definition's {top.sum()}, {(mine & ~top).sum()} outside it")
        # On a slope the cloud's height error is its xy registration times the slope (the wrist
        # camera's points sit 0.8 mm off in x and y: 0.5 mm on a dome's 30° flank).
        assert error.max() < (0.0001 if kind == "block" else 0.0007)
        assert np.degrees(np.arccos(normals.min())) < 4.0
        # The top: within 2 mm of the definition's; a block's whole face but for 3 mm along its edges
        # (the registration's 0.8 mm, and the last 2 mm the plane fits and the edge band leave out), a
        # dome's cap where it rises 0.3 mm over its base (0.93-0.95 of its radius), all of 0.9.
        assert not (mine & ~ndimage.binary_dilation(top, np.ones((5, 5), dtype=bool))).any()
        inner = (ndimage.binary_erosion(top, np.ones((7, 7), dtype=bool)) if kind == "block"
                 else np.hypot(gx, gy) < 0.9 * phantom.dome_radius_m)
        missing = inner & ~mine
        assert not missing.any(), np.c_[gx[missing], gy[missing]]


def test_the_grid_is_spaced_by_the_pads_footprint(surveyed):
    _, surface, pad = surveyed["block"]
    line = line_axis(surface)
    presses, spacing = grid_presses(surface, pad, line, 0.002)
    np.testing.assert_allclose(spacing, pad.size_m)
    xy = np.array([p.start_xy_m for p in presses])
    along = (xy - surface.top_centre_m) @ line / pad.size_m[0]                          # in pad lengths
    across = (xy - surface.top_centre_m) @ np.array([-line[1], line[0]]) / pad.size_m[1]  # in pad widths
    # The footprints tile the face: but for the nodes moved in from the edges, the presses lie on
    # one lattice, a pad's length apart along the rows and a pad's width from row to row.
    centre = np.argmin(np.hypot(along, across))
    k, m = along - along[centre], across - across[centre]
    on_lattice = (np.abs(k - np.round(k)) < 1e-6) & (np.abs(m - np.round(m)) < 1e-6)
    extent = 2 * np.array([surface.top_half_extent_m @ np.abs(line),
                           surface.top_half_extent_m @ np.abs([-line[1], line[0]])])
    counts = np.ceil((extent - pad.config.taxel_pitch_m) / pad.size_m).astype(int)
    assert len(presses) == np.prod(counts)
    for steps, count in ((np.unique(np.round(k[on_lattice])), counts[0]), (np.unique(np.round(m[on_lattice])), counts[1])):
        assert len(steps) >= count - 2 and np.all(np.diff(steps) == 1), steps  # the outermost may move in


def test_adaptive_finds_a_generated_phantoms_inclusions_within_the_targets():
    phantom = generated(0, 0)  # a 119 × 103 mm block, 13.2 mm under 3.0 mm and 12.3 mm under 4.2 mm
    with Examiner(phantom, ExaminerConfig.load()) as examiner:
        report = examiner.run("adaptive")
    score = score_report(report, phantom)
    print(report.text())
    print(score.as_dict())
    assert report.state == "done" and report.max_force_n < 15.0
    assert len(score.eligible) == 2 and all(inc.found for inc in score.eligible)
    assert score.false_inclusions == 0
    for inc in score.eligible:
        assert inc.centre_error_m <= 0.003
        assert abs(inc.diameter_error_m) <= 0.002 and abs(inc.depth_error_m) <= 0.002
    assert report.time_s <= ExaminerConfig.load().time_budget_s + 10.0
    assert report.coverage > 0.9


def test_an_inclusion_free_phantom_is_reported_free():
    phantom = generated(0, 11)  # a 112 × 126 mm block without inclusion
    assert not phantom.inclusions
    with Examiner(phantom, ExaminerConfig.load()) as examiner:
        report = examiner.run("adaptive")
    print(report.text())
    assert report.state == "done" and report.inclusions == []


def test_the_bench_names_what_is_wrong_with_its_arguments(tmp_path):
    assert parse_strategies("grid, adaptive,grid") == ["grid", "adaptive"]
    with pytest.raises(ValueError, match="comma-separated subset of adaptive,learned,grid"):
        parse_strategies("adaptive,random")
    with pytest.raises(ValueError, match="no phantom files"):
        phantom_files(tmp_path)


def test_the_detection_limit_table_bins_by_diameter_and_cover():
    def truth(diameter_mm, cover_mm, found, eligible=True):
        return TrueInclusion("x", np.zeros(2), diameter_mm / 1e3, (cover_mm + diameter_mm / 2) / 1e3, cover_mm / 1e3,
                             eligible, found, None, None, None)

    scores = [Score("a", "adaptive", [truth(5.0, 3.0, True), truth(6.9, 9.9, False), truth(15.0, 10.0, True)], 0),
              Score("b", "adaptive", [truth(8.0, 6.0, True), truth(4.0, 3.0, False, eligible=False)], 1)]
    table = detection_limit(scores)
    assert table["inclusions"] == [[1, 0, 1], [0, 1, 0], [0, 0, 1]]
    assert table["found"] == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
