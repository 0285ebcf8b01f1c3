"""Generated phantoms (``palpation phantoms generate``): deterministic, within their ranges, loadable, reachable.

Seeds 0-99 only: seeds 1000-1019 are the held-out report set (issue 25), never generated here.
"""
import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree

from palpation_ros.config import node_params, read_params_file
from palpation_ros.phantoms.contact import PadConfig
from palpation_ros.phantoms.generate import GeneratorConfig, generate_definition, write_phantoms
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.panda_model import PandaConfig, PandaModel
from palpation_ros.sensors.depth_camera import CameraConfig
from palpation_ros.sim.replay import ReplayRig

from conftest import finished

CONFIG = GeneratorConfig.load()
SHARED = node_params(read_params_file(), "/**")
TOL = 1e-9


def test_a_phantom_is_the_same_whatever_the_count_and_each_differs(tmp_path):
    few = write_phantoms(0, 3, tmp_path / "few", CONFIG)
    many = write_phantoms(0, 6, tmp_path / "many", CONFIG)
    assert [p.name for p, _ in few] == ["gen_s0_000.yaml", "gen_s0_001.yaml", "gen_s0_002.yaml"]
    for (a, _), (b, _) in zip(few, many):
        assert a.read_bytes() == b.read_bytes()
    assert len({p.read_text() for p, _ in many}) == 6
    assert generate_definition(1, 0, CONFIG) != generate_definition(0, 0, CONFIG)
    assert "--seed 0, phantom 2" in few[2][1].description


@pytest.fixture(scope="module")
def fifty(tmp_path_factory):
    """50 phantoms of seed 7, as written and loaded back from their files."""
    out = tmp_path_factory.mktemp("generated")
    return [Phantom.load(path) for path, _ in write_phantoms(7, 50, out, CONFIG)]


def _within(value, bounds):
    return bounds[0] - TOL <= value <= bounds[1] + TOL


def _spread(values, bounds, share=0.7):
    """The values drawn cover most of their range (a generator stuck at one value fails)."""
    return max(values) - min(values) >= share * (bounds[1] - bounds[0])


def test_fifty_phantoms_honour_the_shape_stiffness_and_pose_ranges(fifty):
    ready_pad_z = PandaModel(PandaConfig.from_params(SHARED)).tool_pose(np.array(SHARED["ready_joint_positions_rad"]))[0][2]
    blocks = [p for p in fifty if p.kind == "block"]
    domes = [p for p in fifty if p.kind == "dome"]
    assert len(blocks) >= 15 and len(domes) >= 15
    for p in blocks:
        assert all(_within(s, CONFIG.block_size_m) for s in p.size_m)
        assert _within(p.base_thickness_m, CONFIG.block_thickness_m)
    for p in domes:
        assert _within(p.dome_radius_m, CONFIG.dome_radius_m) and _within(p.base_thickness_m, CONFIG.dome_base_thickness_m)
        assert _within(p.dome_height_m, CONFIG.dome_height_m)
        assert _within((p.size_m[0] - 2 * p.dome_radius_m) / 2, CONFIG.dome_rim_m)
        cap = p.on_top(np.stack(np.meshgrid(p.grid_x, p.grid_y, indexing="ij"), axis=-1))
        assert np.degrees(np.arccos(p.normal[2][cap].min())) <= CONFIG.max_dome_slope_deg + 0.5
    assert _spread([s for p in blocks for s in p.size_m], CONFIG.block_size_m)
    assert _spread([p.dome_radius_m for p in domes], CONFIG.dome_radius_m)
    reach_low = np.array([CONFIG.reach_x_m[0], CONFIG.reach_y_m[0]])
    reach_high = np.array([CONFIG.reach_x_m[1], CONFIG.reach_y_m[1]])
    for p in fifty:
        assert len(p.layers) == 1 and _within(p.layers[0].youngs_modulus_pa, CONFIG.youngs_modulus_pa)
        assert p.position_m[2] == 0.0, "on the table"
        assert p.top_z_m <= ready_pad_z - 0.015, "both arms start above the phantom"
        if p.kind == "block":
            half = p.size_m / 2
            corners = p.to_world(np.array([[sx * half[0], sy * half[1], 0.0] for sx in (-1, 1) for sy in (-1, 1)]))
        else:
            corners = p.position_m + np.array([[sx * p.dome_radius_m, sy * p.dome_radius_m, 0.0]
                                               for sx in (-1, 1) for sy in (-1, 1)])
        assert np.all(corners[:, :2] >= reach_low - TOL) and np.all(corners[:, :2] <= reach_high + TOL), p.name
    assert _spread([p.layers[0].youngs_modulus_pa for p in fifty], CONFIG.youngs_modulus_pa)
    assert _spread([p.yaw_rad for p in fifty], CONFIG.yaw_rad)
    assert _spread([p.position_m[1] for p in fifty], (-0.1, 0.1))


def test_fifty_phantoms_place_their_inclusions_and_free_sites_as_asked(fifty):
    diameters, covers = [], []
    for p in fifty:
        assert len(p.inclusions) <= CONFIG.max_inclusions
        free = [s for s in p.sites if not s.has_inclusion]
        assert 1 <= len(free) <= CONFIG.free_sites[1]
        for inc in p.inclusions:
            over = inc.depth_m - inc.diameter_m / 2  # depth_m is the centre's
            assert _within(inc.diameter_m, CONFIG.inclusion_diameter_m), (p.name, inc)
            assert _within(over, CONFIG.silicone_over_inclusion_m), (p.name, inc)
            assert inc.center_m[2] - inc.diameter_m / 2 >= CONFIG.min_gel_below_m - TOL, "gel below it"
            diameters.append(inc.diameter_m)
            covers.append(over)
        for site in p.sites:
            if p.kind == "block":
                assert np.all(np.abs(site.xy_m) <= p.size_m / 2 - CONFIG.edge_margin_m + TOL), (p.name, site)
            else:
                assert np.hypot(*site.xy_m) <= p.dome_radius_m - CONFIG.edge_margin_m + TOL, (p.name, site)
        for a, b in itertools.combinations(p.sites, 2):
            assert np.linalg.norm(a.xy_m - b.xy_m) >= CONFIG.min_separation_m - TOL, (p.name, a, b)
    assert _spread(diameters, CONFIG.inclusion_diameter_m, 0.9) and _spread(covers, CONFIG.silicone_over_inclusion_m, 0.9)
    counts = [len(p.inclusions) for p in fifty]
    assert set(counts) == set(range(CONFIG.max_inclusions + 1))
    assert 0.06 <= counts.count(0) / len(counts) <= 0.3  # no_inclusion_share 0.15 over 50 phantoms


def test_the_margins_fit_the_pad_and_the_reach_box_is_reachable():
    pad = PadConfig.from_params(SHARED)
    size = np.array([pad.rows, pad.cols]) * pad.taxel_pitch_m
    assert CONFIG.edge_margin_m >= np.hypot(*size) / 2, "a pad centred on a site lies on the top face at any yaw"
    assert CONFIG.min_separation_m > size.max(), "a pad centred on a site never covers another"
    model = PandaModel(PandaConfig.from_params(SHARED))
    _, down = model.tool_pose(model.ready_q)
    top = max(CONFIG.block_thickness_m[1], CONFIG.dome_base_thickness_m[1] + CONFIG.dome_height_m[1])
    for x, y, z in itertools.product(CONFIG.reach_x_m, CONFIG.reach_y_m, (0.005, top + 0.03)):
        q = model.inverse_kinematics(np.array([x, y, z]), down, model.ready_q)  # raises if out of reach
        assert np.all(q - model.lower_limits > 0.1) and np.all(model.upper_limits - q > 0.1), (x, y, z)


def test_impossible_ranges_are_clear_errors():
    with pytest.raises(ValueError, match=r"inclusion_diameter_m must be \[low, high\]"):
        GeneratorConfig(inclusion_diameter_m=(0.015, 0.005))
    with pytest.raises(ValueError, match="steeper than max_dome_slope_deg"):
        GeneratorConfig(dome_height_m=(0.05, 0.06))
    crowded = GeneratorConfig(no_inclusion_share=0.0, min_separation_m=0.2)  # room for one site only
    with pytest.raises(ValueError, match=r"phantom \d+ of seed 3: no place for inclusion 2 on a"):
        for index in range(10):  # up to the first with two inclusions or more
            generate_definition(3, index, crowded)
    with pytest.raises(ValueError, match="must be >= 0"):
        generate_definition(-1, 0, CONFIG)


def test_the_command_writes_the_files_and_prints_only_their_paths(tmp_path, start_palpation):
    helping = start_palpation("phantoms", "generate", "--help")  # side by side, 2 × 60 s
    generating = start_palpation("phantoms", "generate", "--seed", "3", "--count", "2", "--out", str(tmp_path))
    help_text = finished(helping, timeout=120)
    assert help_text.returncode == 0 and "SeedSequence" in help_text.stdout and "--count N" in help_text.stdout
    result = finished(generating, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [str(tmp_path / "gen_s3_000.yaml"), str(tmp_path / "gen_s3_001.yaml")]
    assert Phantom.load(tmp_path / "gen_s3_001.yaml").description.startswith("Generated by palpation phantoms")


def test_a_generated_phantom_is_seen_by_the_camera_and_pressed_by_the_follower():
    """The block of seed 5's first 40 whose inclusion lies farthest from the ready pad: the wrist camera
    sees its whole top face, and the follower presses on that inclusion and on a free site at the
    demonstrations' force, where the skin feels the inclusion as a peak."""
    candidates = []
    for index in range(40):
        definition = generate_definition(5, index, CONFIG)
        if definition["shape"]["kind"] == "block" and definition["inclusions"] and definition["free_sites"]:
            phantom = Phantom(f"gen_s5_{index:03d}", definition)
            inclusion = max(phantom.inclusions, key=lambda inc: np.hypot(*(phantom.to_world(inc.center_m)[:2] - [0.5, 0])))
            candidates.append((np.hypot(*(phantom.to_world(inclusion.center_m)[:2] - [0.5, 0])), index, phantom, inclusion))
    distance, _, phantom, inclusion = max(candidates, key=lambda c: c[0])
    assert distance > 0.1
    free = next(s for s in phantom.sites if not s.has_inclusion)
    rig = ReplayRig(phantom, overrides={"replay_follow_surface": True, "replay_approach_speed_m_per_s": 0.1})
    try:
        points, _ = rig.arm.scan_phantom(CameraConfig())
        local = phantom.to_phantom(points)
        half = phantom.size_m / 2 - 0.003
        gx, gy = np.meshgrid(np.arange(-half[0], half[0], 0.005), np.arange(-half[1], half[1], 0.005), indexing="ij")
        gaps, _ = cKDTree(local[:, :2]).query(np.c_[gx.ravel(), gy.ravel()])
        assert gaps.max() < 0.004, "the cloud covers the whole top face"
        peaks = {}
        for name, xy in (("inclusion", inclusion.center_m[:2]), ("free site", free.xy_m)):
            surface = np.r_[xy, phantom.base_thickness_m]
            above, pressed = surface + [0, 0, 0.01], surface - [0, 0, 0.002]
            path = [above] * 4 + list(np.linspace(above, pressed, 8)) + [pressed] * 24 + [above] * 2  # 0.05 s apart
            run = rig.run(np.array(path), 0.05)
            held = np.flatnonzero(run.pressing)[-20:]  # the last 0.2 s of the press
            normal = run.record.normal_n[held]
            error = np.linalg.norm(run.record.pad_position_m[held, :2] - phantom.to_world(surface)[:2], axis=1)
            print(f"{phantom.name} {name}: {run.state}, force {np.median(run.force_n[held]):.2f} N (max "
                  f"{run.max_force_n:.2f}), xy error {1e3 * error.max():.2f} mm, peak / median taxel "
                  f"{np.mean(normal.max(1) / np.median(normal, 1)):.2f}")
            assert run.state == "done" and run.max_force_n < rig.config.replay_force_limit_n
            assert abs(np.median(run.force_n[held]) - rig.config.replay_force_target_n) < 0.5
            assert error.max() < 0.003
            peaks[name] = np.mean(normal.max(1) / np.median(normal, 1))
    finally:
        rig.close()
    assert peaks["inclusion"] > 1.5 and peaks["free site"] < 1.3
