"""``palpation examine`` on bags the project writes from real lockstep-rig demonstrations (real PyBullet,
pinocchio and MCAP, ``palpation demos``' writer): coverage of a single press and of three strokes, two
inclusions located, the JSON and PNGs of the CLI, and clear errors for bags that lack what it needs."""
import json
import multiprocessing
import shutil
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import yaml

from palpation_ros.bags import BagReader, BagWriter
from palpation_ros.config import config_dir
from palpation_ros.examination.config import ExaminationConfig
from palpation_ros.examination.grid import TopGrid
from palpation_ros.examination.record import load_record
from palpation_ros.examination.report import examine_bag
from palpation_ros.learning.demonstrations import record_demonstration
from palpation_ros.phantoms.contact import Pad
from palpation_ros.sim.rig import TeleopRig

SEED = 0
INCLUSION_TOLERANCE_M = 0.005  # the target


def press_demonstration(folder) -> dict:
    """A demonstration cut just before its first stroke: the pad descends and presses at one place."""
    rig = TeleopRig(seed=SEED)
    first_stroke_s = next(s.t0 for s in rig.demonstrator.segments if s.phase == "stroke")
    rig.close()
    return {"out": folder / "bag", "seed": SEED, "duration_s": first_stroke_s}


def strokes_demonstration(folder) -> tuple[dict, object]:
    """The first three strokes of a demonstration on a copy of the silicone block whose two inclusions sit
    where those strokes go (a whole demonstration takes minutes to simulate and record on this machine).

    Returns (the recording's arguments, the phantom definition's path). The inclusions are placed from the
    demonstrator's own plan: one between the first two strokes' lines, one off-centre under the third.
    """
    definition = yaml.safe_load((config_dir() / "phantoms" / "silicone_block.yaml").read_text())
    phantom_path = folder / "early_lumps.yaml"
    phantom_path.write_text(yaml.safe_dump(definition))
    rig = TeleopRig(phantom=str(phantom_path), seed=SEED)
    segments, phantom = rig.demonstrator.segments, rig.phantom
    rig.close()
    lines = [float(phantom.to_phantom(s.start)[0]) for s in segments if s.phase == "press"][:3]
    duration_s = [s.t1 for s in segments if s.phase == "release"][2]
    definition["inclusions"] = [
        {"label": "lump", "center_xy_m": [round((lines[0] + lines[1]) / 2, 4), 0.03], "depth_m": 0.01,
         "diameter_m": 0.01},
        {"label": "lump", "center_xy_m": [round(lines[2] - 0.003, 4), -0.025], "depth_m": 0.01, "diameter_m": 0.01}]
    phantom_path.write_text(yaml.safe_dump(definition))
    return {"out": folder / "bag", "phantom": str(phantom_path), "seed": SEED, "duration_s": duration_s}, phantom_path


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Both demonstrations, recorded side by side in two processes (the rig is one core; the suite leaves
    the second idle): the press's bag, and the strokes' bag with its phantom definition's path."""
    press = press_demonstration(tmp_path_factory.mktemp("press"))
    strokes, phantom_path = strokes_demonstration(tmp_path_factory.mktemp("strokes"))
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        recorded = [pool.submit(record_demonstration, **arguments) for arguments in (press, strokes)]
        press_bag, strokes_bag = (future.result() for future in recorded)
    return press_bag, (strokes_bag, phantom_path)


@pytest.fixture(scope="module")
def press_bag(recordings):
    return recordings[0]


@pytest.fixture(scope="module")
def strokes_bag(recordings):
    """(bag, phantom definition path)"""
    return recordings[1]


def copy_bag(source, target, keep=lambda message: True, replace=None):
    """Rewrite ``source`` into ``target`` with the same topics, keeping some messages, some replaced."""
    reader = BagReader(source)
    topics = reader.topics()
    with BagWriter(target) as writer:
        for message in reader.messages():
            if not keep(message):
                continue
            topic = topics[message.topic]
            if message.topic not in writer.topics:
                writer.add_topic(topic.name, topic.type, topic.offered_qos_profiles, topic.definition)
            data = replace(message) if replace is not None else message.data
            writer.write(message.topic, data, message.log_time_ns)
    return target


def test_a_press_covers_the_pad_footprint_and_finds_no_inclusion(press_bag):
    examination = examine_bag(press_bag)
    pad = examination.pad
    assert examination.phantom.name == "silicone_block"   # named by the bag's custom_data
    # The pad slides a little (~1-2 mm) while the hand's press builds up: the covered area is one
    # footprint of 4 × 6 taxels at 4.7 mm (18.8 × 28.2 mm), stretched by that slide, to within the rim
    # cells of a 1 mm grid, and every covered cell lies under the pad at one of its touching poses.
    position, rotation, _ = examination.record.pad_in(examination.phantom)
    touching = (examination.record.normal_n > ExaminationConfig().contact_threshold_n).any(axis=1)
    slide = np.ptp(position[touching, :2], axis=0)
    assert np.all(slide < 0.004)
    rim = (pad.size_m.sum() * 2) * 1e-3
    area = examination.coverage * examination.grid.area_m2
    assert np.prod(pad.size_m) - rim < area < np.prod(pad.size_m + slide) + rim
    gx, gy = np.meshgrid(examination.grid.x_m, examination.grid.y_m, indexing="ij")
    cells = np.c_[gx[examination.covered], gy[examination.covered]]
    reach = pad.size_m / 2 + 1e-3     # the pad stays aligned with the phantom axes (pointing straight down)
    assert np.all(cells >= position[touching, :2].min(axis=0) - reach)
    assert np.all(cells <= position[touching, :2].max(axis=0) + reach)
    assert examination.map.inclusions == []
    summary = examination.summary()
    assert summary["inclusions"] == [] and all(inc["error_m"] is None for inc in summary["true_inclusions"])


def test_strokes_locate_both_inclusions_and_cover_their_swath(strokes_bag):
    bag, phantom_path = strokes_bag
    examination = examine_bag(bag, str(phantom_path))
    summary = examination.summary()
    truth = [inc.center_m[:2] for inc in examination.phantom.inclusions]
    found = np.array([[inc["x"], inc["y"]] for inc in summary["inclusions"]])
    assert len(found) == len(truth) == 2
    for centre in truth:
        assert np.linalg.norm(found - centre, axis=1).min() < INCLUSION_TOLERANCE_M
    assert all(inc["error_m"] < INCLUSION_TOLERANCE_M for inc in summary["true_inclusions"])
    assert all(contrast > ExaminationConfig().inclusion_contrast for contrast in summary["inclusion_contrast"])
    # Away from the inclusions the flat-fielded map is even: no taxel rows, nothing near the threshold.
    gx, gy = np.meshgrid(examination.grid.x_m, examination.grid.y_m, indexing="ij")
    away = np.isfinite(examination.map.contrast)
    for centre in truth:
        away &= np.hypot(gx - centre[0], gy - centre[1]) > 0.012
    assert np.quantile(examination.map.contrast[away], 0.99) < 1.1
    # Coverage: every cell under a pressing taxel's centre is covered, and the map is defined there...
    record, phantom, grid, pad = examination.record, examination.phantom, examination.grid, examination.pad
    position, rotation, _ = record.pad_in(phantom)
    pressed = record.normal_n.sum(axis=1) > ExaminationConfig().press_threshold_n
    centres = grid.taxel_points(pad, position[pressed], rotation[pressed])[..., :2].reshape(-1, 2)
    cells = grid.cell_of(centres)
    assert np.all(examination.covered.ravel()[cells[cells >= 0]])
    assert np.isfinite(examination.map.contrast.ravel()[cells[cells >= 0]]).mean() > 0.99
    # ... and the covered area is the three swaths: their bounding box at most, most of it at least.
    touching = (record.normal_n > ExaminationConfig().contact_threshold_n).any(axis=1)
    span = np.ptp(position[touching, :2], axis=0) + pad.size_m
    assert 0.8 * np.prod(span) < summary["coverage"] * grid.area_m2 <= np.prod(span) + 1e-9
    # Surroundings: two 1 cm layers of 60 kPa silicone, E / thickness = 3 MPa/m, a little stiffer under a
    # pad pressed 2-3 mm (the neo-Hookean column stiffens).
    assert 3.0e6 < summary["background_stiffness_pa_per_m"] < 4.0e6


def test_cli_json_and_plots(strokes_bag, tmp_path):
    bag, phantom_path = strokes_bag
    out = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "examine", "--bag", str(bag),
                          "--phantom", str(phantom_path), "--json", "--plots", str(tmp_path / "plots")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert 0.0 < summary["coverage"] < 1.0
    assert len(summary["inclusions"]) == 2 and all(set(inc) == {"x", "y"} for inc in summary["inclusions"])
    assert summary["grid_resolution_m"] == pytest.approx([0.001, 0.001])
    # The Gaussian-process map's section (examination/stiffness_map.py), added beside the keys above.
    section = summary["stiffness_map"]
    print("stiffness map:", section["inclusions"], section["true_inclusions"])
    assert len(section["inclusions"]) == 2
    assert all({"x", "y", "diameter_m", "depth_m", "cover_m", "confidence"} <= set(inc) for inc in section["inclusions"])
    assert all(inc["error_m"] < INCLUSION_TOLERANCE_M for inc in section["true_inclusions"])
    for name in ("inclusion_map.png", "coverage.png"):
        path = tmp_path / "plots" / name
        assert str(path) in summary["plots"]
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_bag_without_the_taxels_names_what_is_missing(press_bag, tmp_path):
    bag = copy_bag(press_bag, tmp_path / "poses_only", keep=lambda m: m.topic == "/follower/ee_pose")
    with pytest.raises(ValueError, match=r"lacks /tactile/forces \(sensor_msgs/msg/Image; or the older "
                                         r"/tactile/taxels, std_msgs/msg/Float32MultiArray\)"):
        examine_bag(bag)
    bag = copy_bag(press_bag, tmp_path / "neither", keep=lambda m: m.topic.startswith("/leader/"))
    out = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "examine", "--bag", str(bag)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert "/follower/ee_pose (geometry_msgs/msg/PoseStamped)" in out.stderr
    with pytest.raises(ValueError, match="unknown phantom 'no_such_phantom'; available: .*silicone_block"):
        examine_bag(press_bag, "no_such_phantom")


def _encoder(kind: str):
    from mcap_ros2._dynamic import serialize_dynamic

    from palpation_ros.bags.msgdefs import message_definition

    return serialize_dynamic(kind, message_definition(kind))[kind]


def test_a_taxel_layout_other_than_the_pad_is_refused(press_bag, tmp_path):
    from palpation_ros.sensors.taxels import image_fields

    image = _encoder("sensor_msgs/msg/Image")
    nine = bytes(image({"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "tactile_pad"},
                        **image_fields(np.zeros((3, 3, 3)))}))
    bag = copy_bag(press_bag, tmp_path / "three_by_three",
                   replace=lambda m: nine if m.topic == "/tactile/forces" else m.data)
    with pytest.raises(ValueError, match=r"/tactile/forces: expected a 4 × 6 taxel image, got 3 × 3"):
        examine_bag(bag)


def test_a_bag_from_before_the_stamped_taxels_reads_the_same(press_bag, tmp_path):
    """Older bags carry /tactile/taxels (Float32MultiArray, no header) and unprefixed joint names;
    the demonstrations log each message at its stamp, so both forms give the same record."""
    from palpation_ros.bags.msgdefs import message_definition
    from palpation_ros.sensors.taxels import taxel_readings

    legacy_type = "std_msgs/msg/Float32MultiArray"
    multiarray = _encoder(legacy_type)
    reader = BagReader(press_bag)
    with BagWriter(tmp_path / "legacy") as writer:
        for message in reader.messages(topics=["/follower/ee_pose", "/tactile/forces"], decode=True):
            if message.topic == "/tactile/forces":
                readings = taxel_readings(message.decoded, 4, 6, message.topic)
                data = bytes(multiarray({"layout": {"dim": [{"label": "row", "size": 4, "stride": 72},
                                                            {"label": "col", "size": 6, "stride": 18},
                                                            {"label": "channel", "size": 3, "stride": 3}],
                                                    "data_offset": 0}, "data": readings.ravel().tolist()}))
                topic, kind = "/tactile/taxels", legacy_type
            else:
                data, topic, kind = message.data, message.topic, "geometry_msgs/msg/PoseStamped"
            writer.add_topic(topic, kind, definition=message_definition(kind))
            writer.write(topic, data, message.log_time_ns)
    old, new = (load_record(bag, "/follower/ee_pose", "/tactile/forces", 4, 6) for bag in (tmp_path / "legacy", press_bag))
    assert len(old.time_s) == len(new.time_s) > 100
    np.testing.assert_allclose(old.readings, new.readings, atol=1e-6)
    np.testing.assert_allclose(old.pad_position_m, new.pad_position_m, atol=1e-9)
    assert examine_bag(tmp_path / "legacy").summary()["coverage"] == pytest.approx(
        examine_bag(press_bag).summary()["coverage"], abs=1e-6)


def test_a_truncated_bag_is_examined_up_to_its_last_chunk(press_bag, tmp_path):
    """A recorder killed mid-run leaves an MCAP without summary: what is there still counts."""
    whole = load_record(press_bag, "/follower/ee_pose", "/tactile/forces", 4, 6)
    cut = tmp_path / "cut"
    shutil.copytree(press_bag, cut)
    mcap = next(cut.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 3 // 4])
    examination = examine_bag(cut)
    assert examination.record.truncated and examination.summary()["truncated"]
    assert 0 < len(examination.record.time_s) < len(whole.time_s)


def test_footprint_rasterisation_hits_every_cell_under_a_taxel():
    """The sampled squares cover the cells exactly: a pad at a cell-aligned pose covers 19 × 28 cells."""
    from palpation_ros.phantoms.phantom import Phantom

    phantom = Phantom.load("silicone_block")
    grid = TopGrid(phantom, 0.001)
    pad = Pad()
    rotation = np.diag([1.0, -1.0, -1.0])[None]        # pointing down, as the demonstrator holds it
    (_, cells), = grid.footprint_cells(pad, np.array([[0.0, 0.0, 0.02]]), rotation)
    hit = np.unique(cells[cells >= 0])
    # 18.8 mm × 28.2 mm centred on a cell corner: the cells whose centres it covers are 18 × 28.
    assert len(hit) == 18 * 28
    ij = np.c_[hit // grid.shape[1], hit % grid.shape[1]]
    assert np.ptp(ij[:, 0]) == 17 and np.ptp(ij[:, 1]) == 27


def test_readings_inside_a_gap_of_the_pose_stream_are_dropped():
    from palpation_ros.examination.record import MAX_POSE_GAP_S, timed_readings

    pose_ns = np.r_[np.arange(0, 1_000_000_000, 2_000_000), np.arange(3_000_000_000, 4_000_000_000, 2_000_000)]
    taxel_ns = np.arange(5_000_000, 4_000_000_000, 10_000_000)
    timed = timed_readings(pose_ns, taxel_ns)
    in_gap = (taxel_ns > 1_000_000_000) & (taxel_ns < 3_000_000_000)  # a 2 s stall of the pose stream
    assert MAX_POSE_GAP_S < 2.0
    np.testing.assert_array_equal(timed, ~in_gap)
