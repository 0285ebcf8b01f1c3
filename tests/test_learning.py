"""Learning the palpation path: demonstrations → bags → dataset → models → file → rollout → node.

Three short scripted demonstrations (22 s each) are recorded once with `palpation demos`; a tiny
training run goes through `palpation train` and `palpation evaluate` as a user runs them (both
tests/conftest.py's fixtures ``demos`` and ``model_file``: tests/test_replay_graph.py replays that model).
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from palpation_ros.bags.reader import BagReader
from palpation_ros.bags.writer import BagWriter
from palpation_ros.config import config_dir
from palpation_ros.learning.dataset import (DatasetConfig, Demonstration, demonstration_bags, load_demonstrations,
                                            read_demonstration, split, windows)
from palpation_ros.learning.models import PathNet
from palpation_ros.learning.path import PathModel, first_window_from_poses, generate_path, load_model_file
from palpation_ros.learning.training import TrainingConfig, train
from palpation_ros.nn.stream import TCNStream
from palpation_ros.nn.tcn import TCN, TCNConfig
from palpation_ros.phantoms.phantom import Phantom

from conftest import DEMO_S, DEMO_SEED, finished
from domains import domain_id


def palpation(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_demonstration_bags_hold_the_graph_topics_at_their_rates(demos):
    from palpation_ros.bags.reader import info
    from palpation_ros.topics import TOPICS

    bags = demonstration_bags(demos)
    assert [b.name for b in bags] == [f"demo_{seed:03d}" for seed in range(DEMO_SEED, DEMO_SEED + 3)]
    summary = info(bags[0])
    topics = {t["name"]: t for t in summary["topics"]}
    assert {name: topics[name]["type"] for name in TOPICS} == {name: t for name, (t, _) in TOPICS.items()}
    assert topics["/follower/ee_pose"]["rate_hz"] == pytest.approx(500.0, rel=0.01)
    assert topics["/tactile/forces"]["rate_hz"] == pytest.approx(100.0, rel=0.01)
    assert topics["/phantom/points"]["count"] == 1
    assert summary["duration_s"] == pytest.approx(DEMO_S, abs=0.01)
    assert BagReader(bags[0]).metadata["custom_data"]["phantom"] == "silicone_block"
    # Each demonstration is its own seed: the paths differ.
    a, b = (read_demonstration(bag) for bag in bags[:2])
    assert not np.allclose(a.xyz_m[:100], b.xyz_m[:100])


def test_dataset_is_the_contact_span_in_the_phantom_frame(demos):
    config = DatasetConfig.load()
    demo = read_demonstration(demonstration_bags(demos)[0], config)
    phantom = Phantom.load("silicone_block")
    assert demo.phantom == "silicone_block" and demo.period_s == 0.05
    # First contact is after the approach and descent (a few s in), and the span reaches the end.
    assert 1.0 < demo.start_time_s - 1.7e9 < 6.0
    assert demo.duration_s > DEMO_S - 8.0
    # Phantom frame: the first sample is on the surface (the pad has just touched), at the -y end of
    # the first stroke, near the -x edge; the stroke runs along +y.
    x0, y0, z0 = demo.xyz_m[0]
    assert abs(z0 - phantom.sample_fields(np.array([[x0, y0]]))[0, 0]) < 0.004
    assert x0 < -0.04 and y0 < -0.03
    assert demo.xyz_m[:, 1].max() - y0 > 0.05
    inputs, targets, index = windows([demo], config)
    assert inputs.shape[1:] == (50, 3) and targets.shape == inputs.shape and index.shape == inputs.shape[:2]
    np.testing.assert_allclose(targets[0, :-1], inputs[0, 1:])
    np.testing.assert_allclose(inputs[1, 0], demo.xyz_m[config.window_stride], rtol=1e-6)


def test_split_keeps_demonstrations_whole_and_is_seeded(demos):
    config = DatasetConfig.load()
    all_demos = load_demonstrations(demos, config)
    train, test = split(all_demos, config)
    assert len(train) == 2 and len(test) == 1
    assert not {d.name for d in train} & {d.name for d in test}
    assert [d.name for d in split(all_demos, config)[1]] == [d.name for d in test]
    with pytest.raises(ValueError, match="at least 2 demonstrations"):
        split(all_demos[:1], config)


def _copy_shuffled(source, out, pose_topic, tactile_topic):
    """The pose and tactile messages of ``source`` under other names, written in shuffled order
    among an extra topic, with no phantom in the metadata."""
    reader = BagReader(source)
    messages = [m for m in reader.messages(topics=["/follower/ee_pose", "/tactile/forces", "/tactile/wrench"])]
    order = np.random.default_rng(0).permutation(len(messages))
    names = {"/follower/ee_pose": pose_topic, "/tactile/forces": tactile_topic, "/tactile/wrench": "/extra/wrench"}
    with BagWriter(out) as writer:
        for topic, info in reader.topics().items():
            if topic in names:
                writer.add_topic(names[topic], info.type)
        for i in order:
            m = messages[i]
            writer.write(names[m.topic], m.data, m.log_time_ns)


def test_extraction_from_another_bag_with_extra_topics_and_shuffled_messages(demos, tmp_path):
    source = demonstration_bags(demos)[0]
    _copy_shuffled(source, tmp_path / "other", "/arm/tool_pose", "/skin/taxels")
    config = DatasetConfig.load(pose_topic="/arm/tool_pose", tactile_topic="/skin/taxels")
    other = read_demonstration(tmp_path / "other", config)
    original = read_demonstration(source)
    assert other.phantom == "silicone_block"  # no phantom in the bag: the default
    np.testing.assert_allclose(other.xyz_m, original.xyz_m, atol=1e-9)
    # A phantom given explicitly wins: the same block placed elsewhere is another phantom frame.
    moved = tmp_path / "moved_block.yaml"
    moved.write_text((config_dir() / "phantoms" / "silicone_block.yaml").read_text()
                     .replace("position_m: [0.5, 0.0, 0.0]", "position_m: [0.48, 0.01, 0.0]"))
    shifted = read_demonstration(tmp_path / "other", config, phantom=str(moved))
    assert shifted.phantom == "moved_block"
    np.testing.assert_allclose(shifted.xyz_m, original.xyz_m + [0.02, -0.01, 0.0], atol=1e-9)


def test_bags_lacking_topics_or_truncated_or_corrupt_are_clear_errors(demos, tmp_path):
    source = demonstration_bags(demos)[0]
    _copy_shuffled(source, tmp_path / "renamed", "/a", "/b")
    with pytest.raises(ValueError, match=r"lacks /follower/ee_pose \(geometry_msgs/msg/PoseStamped\)"):
        read_demonstration(tmp_path / "renamed")
    with pytest.raises(ValueError, match=r"lacks /tactile/forces \(sensor_msgs/msg/Image; or the older "
                                         r"/tactile/taxels, std_msgs/msg/Float32MultiArray\)"):
        read_demonstration(tmp_path / "renamed", DatasetConfig.load(pose_topic="/a"))
    mcap = next(source.glob("*.mcap"))
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    with pytest.raises(ValueError, match="truncated"):
        read_demonstration(truncated)
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3: len(data) // 3 + 64] = b"\xff" * 64
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="corrupt"):
        read_demonstration(corrupt)
    (tmp_path / "text.mcap").write_text("not a bag")
    with pytest.raises(ValueError, match="not an MCAP file"):
        read_demonstration(tmp_path / "text.mcap")
    result = palpation("train", "--bags", str(tmp_path / "nowhere"), "--model", "tcn", "--out", str(tmp_path / "m.pt"))
    assert result.returncode == 2 and "does not exist" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("kind", ["tcn", "gru", "lstm", "rnn"])
def test_streamed_rollout_equals_the_windowed_computation(kind):
    torch.manual_seed(0)
    norm = {"mean_m": np.zeros(3), "std_m": np.full(3, 0.05), "step_std_m": np.full(3, 1e-3),
            "low_m": np.full(3, -1.0), "high_m": np.full(3, 1.0)}
    for layout in ("joint", "per_coordinate"):
        model = PathModel(kind, PathNet(kind, layout, hidden=16, progress=True).eval(), norm, 50, 0.05, 400.0)
        first = np.random.default_rng(1).normal(0.0, 0.05, (50, 3))
        path = model.rollout(first, 120)
        np.testing.assert_array_equal(path[:50], first)
        reference = first.copy()
        for t in range(50, 120):
            recent = reference[t - 50:t]
            step = model._next_steps(recent[None], np.arange(t - 50, t))[0, -1]
            reference = np.vstack([reference, np.clip(recent[-1] + step, -1.005, 1.005)])
        # Streamed (TCN of receptive field 31 <= 50, recurrent lanes) or windowed (TCN z: 61): exact.
        np.testing.assert_allclose(path, reference, atol=1e-7)
    with pytest.raises(ValueError, match="first window must be 50"):
        model.rollout(first[:10], 100)


def test_the_shipped_gru_saved_with_the_bare_torch_layer_loads_into_the_shared_recurrent_network():
    """models/path_gru.pt names the GRU's weights ``nets.xyz.sequence.weight_ih_l0`` (the torch layer was
    the net's ``sequence``); nn.recurrent holds it as ``sequence.rnn``: the file's weights land there."""
    shipped = Path(__file__).parents[1] / "models" / "path_gru.pt"
    saved = torch.load(shipped, weights_only=True)["models"]["gru"]["state"]
    net = load_model_file(shipped)[0]["gru"].net
    assert "nets.xyz.sequence.weight_ih_l0" in saved and "nets.xyz.sequence.rnn.weight_ih_l0" in net.state_dict()
    for name, value in net.nets["xyz"].sequence.rnn.state_dict().items():
        assert torch.equal(value, saved[f"nets.xyz.sequence.{name}"])
    again = PathNet("gru", "joint", 150, progress=True)
    again.load_state_dict(net.state_dict())  # and a file saved now, in the new names, loads too
    broken = dict(saved, **{"nets.xyz.sequence.weight_typo_l0": saved["nets.xyz.sequence.weight_ih_l0"]})
    with pytest.raises(RuntimeError, match="weight_typo_l0"):
        again.load_state_dict(broken)


def test_the_shared_stream_equals_the_full_sequence_in_the_path_models_block_shape():
    """locuslab's block (two convolutions, ReLU after the sum), with a 1 × 1 skip where the width
    changes; in float64 the only difference is rounding."""
    torch.manual_seed(0)
    tcn = TCN(5, 12, TCNConfig(kernel_size=3, dilations=(1, 2, 4))).double().eval()
    assert tcn.receptive_field == 1 + 2 * 2 * 7 and isinstance(tcn.blocks[0].skip, torch.nn.Conv1d)
    x = torch.randn(3, 60, 5, dtype=torch.float64)
    with torch.no_grad():
        full = tcn(x).numpy()
    stream = TCNStream(tcn, batch=3)
    np.testing.assert_allclose(np.stack([stream.step(x[:, t].numpy()) for t in range(60)], axis=1), full,
                               rtol=0, atol=1e-12)
    stream.reset()
    np.testing.assert_allclose(stream.step(x[:, 0].numpy()), full[:, 0], rtol=0, atol=1e-12)


def _wave_demonstration(k: int) -> Demonstration:
    t = np.arange(300) * 0.05
    xyz = np.stack([0.01 * np.sin(t + k), 0.02 * np.cos(0.5 * t), 0.003 * np.sin(3 * t)], axis=1)
    return Demonstration(f"wave_{k}", "silicone_block", 0.05, xyz, 0.0)


def test_path_training_runs_the_shared_loop_for_every_epoch_and_is_seeded():
    demonstrations = [_wave_demonstration(k) for k in range(2)]
    config = TrainingConfig(epochs=2, hidden_units=8)
    torch.manual_seed(config.seed)
    untrained = PathNet("tcn", config.layout, 8, progress=config.progress).state_dict()
    first, second = (train(["tcn", "gru"], demonstrations, [], DatasetConfig(), config) for _ in range(2))
    for kind in ("tcn", "gru"):
        a, b = first.models[kind].net.state_dict(), second.models[kind].net.state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a)
        assert not first.models[kind].net.training
    trained = first.models["tcn"].net.state_dict()
    assert not all(torch.equal(trained[k], untrained[k]) for k in trained)


def test_tiny_training_end_to_end(demos, model_file, tmp_path, start_palpation):
    blob = torch.load(model_file, weights_only=True)  # no pickled code in the file
    assert blob["format"] == "palpation_ros.path_model/1" and set(blob["models"]) == {"tcn"}
    assert len(blob["data_hash"]) == 64 and len(blob["train_demos"]) == 2 and len(blob["test_demos"]) == 1
    assert blob["config"]["seed"] == 3 and blob["config"]["epochs"] == 2 and blob["dataset"]["window_in"] == 50
    assert set(blob["normalisation"]) == {"mean_m", "std_m", "step_std_m", "low_m", "high_m"}
    # Seeded: the same command gives the same weights. The three commands run side by side.
    again = tmp_path / "again.pt"
    training = start_palpation("train", "--bags", str(demos), "--model", "tcn", "--out", str(again),
                               "--epochs", "2", "--seed", "3")
    as_json = start_palpation("evaluate", "--bags", str(demos), "--model", str(model_file), "--json",
                              "--plots", str(tmp_path / "plots"))
    as_text = start_palpation("evaluate", "--bags", str(demos), "--model", str(model_file))
    result = finished(training)
    assert result.returncode == 0, result.stderr
    second = torch.load(again, weights_only=True)
    state, state2 = blob["models"]["tcn"]["state"], second["models"]["tcn"]["state"]
    assert all(torch.equal(state[k], state2[k]) for k in state)
    result = finished(as_json)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    figures = report["models"]["tcn"]
    assert set(figures) == {"rollout_mae_m", "teacher_forced_mae_m", "rollout_dtw"}
    for key in figures:
        assert set(figures[key]) == {"x", "y", "z"} and all(np.isfinite(v) and v >= 0 for v in figures[key].values())
    # Even a tiny model predicts one sample ahead from the true window to well under a centimetre.
    assert max(figures["teacher_forced_mae_m"].values()) < 0.005
    assert sorted(os.listdir(tmp_path / "plots")) == ["path_3d.png", "path_x.png", "path_y.png", "path_z.png"]
    baseline = report["demonstration_baseline"]  # the 2 training demonstrations against the held-out one
    assert baseline["pairs"] == 2 and set(baseline["rollout_mae_m"]) == {"x", "y", "z"}
    result = finished(as_text)
    assert result.returncode == 0 and "rollout MAE x/y/z (mm)" in result.stdout and "demo_" in result.stdout
    assert "each training demonstration itself as the path" in result.stdout
    assert report["single_path_floor"]["demonstrations"] == 1
    assert max(report["single_path_floor"]["rollout_mae_m"].values()) == 0.0  # one demonstration is its own median
    assert "the best single path" in result.stdout
    assert report["training_median_path"]["demonstrations"] == 2 and "median of the 2 training" in result.stdout


def test_demonstration_baseline_is_zero_for_the_same_path_and_dtw_forgives_timing():
    from palpation_ros.learning.dataset import Demonstration
    from palpation_ros.learning.evaluation import demonstration_baseline

    t = np.arange(400) * 0.05
    stroke = np.c_[0.001 * t, 0.03 * np.sin(0.5 * t), np.full_like(t, -0.003)]

    def demo(name, xyz):
        return Demonstration(name, "silicone_block", 0.05, xyz, 0.0)

    same = demonstration_baseline([demo("a", stroke)], [demo("b", stroke)], 50)
    assert max(same["rollout_mae_m"].values()) == 0.0 and max(same["rollout_dtw"].values()) == 0.0
    # the same strokes 10 % slower (and so longer): far off sample by sample, close once aligned
    slow = np.c_[0.001 * t / 1.1, 0.03 * np.sin(0.5 * t / 1.1), np.full_like(t, -0.003)]
    late = demonstration_baseline([demo("a", stroke[:360])], [demo("b", slow)], 50)
    assert late["rollout_mae_m"]["y"] > 0.005  # millimetres on strokes of ±30 mm
    held = stroke[np.minimum(np.arange(len(slow)), 359), 1]  # as the baseline compares, sample by sample
    assert late["rollout_dtw"]["y"] < 0.3 * np.linalg.norm(held - slow[:, 1])  # Euclidean, like DTW
    with pytest.raises(ValueError, match="needs training and held-out"):
        demonstration_baseline([], [demo("b", stroke)], 50)


def test_single_path_floor_is_the_pointwise_median_and_no_other_path_beats_it():
    from palpation_ros.learning.dataset import Demonstration
    from palpation_ros.learning.evaluation import single_path_floor

    rng = np.random.default_rng(7)
    t = np.arange(300) * 0.05
    stroke = np.c_[0.001 * t, 0.03 * np.sin(0.5 * t), np.full_like(t, -0.003)]
    demos = [Demonstration(f"d{i}", "silicone_block", 0.05, stroke[: 260 + 20 * i] + 0.002 * i, 0.0)
             for i in range(3)]
    floor = single_path_floor(demos, 50)
    # three copies 2 mm apart: the middle one is the median, 4 mm of deviation per sample while all three
    # run (t < 260), then 2 mm between the last two, then nothing for the longest alone
    counts = np.array([210, 20, 20])
    expected = (counts @ np.array([0.004, 0.002, 0.0])) / (counts @ np.array([3, 2, 1]))
    assert floor["rollout_mae_m"] == pytest.approx({"x": expected, "y": expected, "z": expected})
    for _ in range(20):  # any other single path scores worse
        other = stroke + rng.normal(0.0, 0.001, 3)
        errors = np.concatenate([np.abs(other[50: len(d.xyz_m)] - d.xyz_m[50:]) for d in demos])
        assert (errors.mean(axis=0) >= np.array(list(floor["rollout_mae_m"].values())) - 1e-12).all()
    with pytest.raises(ValueError, match="at most 50 samples"):
        single_path_floor([Demonstration("s", "silicone_block", 0.05, stroke[:40], 0.0)], 50)


def test_training_median_path_is_chosen_without_the_held_out_demonstrations():
    from palpation_ros.learning.dataset import Demonstration
    from palpation_ros.learning.evaluation import single_path_floor, training_median_path

    t = np.arange(300) * 0.05
    stroke = np.c_[0.001 * t, 0.03 * np.sin(0.5 * t), np.full_like(t, -0.003)]

    def demo(name, xyz):
        return Demonstration(name, "silicone_block", 0.05, xyz, 0.0)

    # training copies 0, 2 and 10 mm off: their median is the 2 mm one, whatever the outlier
    train = [demo(f"t{i}", stroke + offset) for i, offset in enumerate((0.0, 0.002, 0.010))]
    median = training_median_path(train, [demo("h", stroke + 0.001)], 50)
    assert median["demonstrations"] == 3
    assert median["rollout_mae_m"] == pytest.approx({"x": 0.001, "y": 0.001, "z": 0.001})
    # held-out copies 0, 2 and 6 mm off: the floor, their own median in hindsight, is 2 mm off and
    # scores 2 mm; a path chosen beforehand scores as well only if it lands on that median
    held_out = [demo(f"h{i}", stroke + offset) for i, offset in enumerate((0.0, 0.002, 0.006))]
    assert single_path_floor(held_out, 50)["rollout_mae_m"]["y"] == pytest.approx(0.002)
    for shift, expected in ((0.0, 0.008 / 3), (0.002, 0.002), (0.003, 0.007 / 3)):
        scored = training_median_path([demo("t", stroke + shift)], held_out, 50)["rollout_mae_m"]
        assert scored == pytest.approx({"x": expected, "y": expected, "z": expected})
    with pytest.raises(ValueError, match="needs training and held-out"):
        training_median_path([], held_out, 50)


def test_generate_path_and_first_window_from_the_follower_poses(demos, model_file):
    demo = read_demonstration(demonstration_bags(demos)[0])
    models, blob = load_model_file(model_file)
    path, period = generate_path(model_file, demo.xyz_m[:50], 300)
    assert path.shape == (300, 3) and period == 0.05
    np.testing.assert_array_equal(path, models["tcn"].rollout(demo.xyz_m[:50], 300))
    default, _ = generate_path(model_file, demo.xyz_m[:50])
    assert len(default) == blob["path_points"]
    # A 500 Hz pose stream in the world frame resampled into the phantom frame at 20 Hz.
    phantom = Phantom.load("silicone_block")
    t = np.arange(0, 3.0, 0.002)
    local = np.c_[0.01 * t, 0.02 * t, np.full_like(t, 0.03)]
    window = first_window_from_poses(t, phantom.to_world(local), phantom, 50, 0.05)
    np.testing.assert_allclose(window[-1], local[-1], atol=1e-9)
    np.testing.assert_allclose(np.diff(window[:, 1]), 0.02 * 0.05, atol=1e-9)
    with pytest.raises(ValueError, match="covers 1.00 s"):
        first_window_from_poses(t[t <= 1.0], phantom.to_world(local[t <= 1.0]), phantom, 50, 0.05)
    with pytest.raises(ValueError, match="no model 'gru'"):
        generate_path(model_file, demo.xyz_m[:50], 100, name="gru")


def test_path_generator_node_publishes_the_rollout_over_dds(demos, model_file):
    import rclpy
    from nav_msgs.msg import Path as PathMsg
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from palpation_ros.ros.messages import read_path
    from palpation_ros.ros.qos import LATCHED_QOS
    from palpation_ros.nodes.path_generator import PathGeneratorNode

    os.environ["ROS_DOMAIN_ID"] = str(domain_id(__name__))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    rclpy.init()
    bag = demonstration_bags(demos)[1]
    try:
        nodes = [PathGeneratorNode(parameter_overrides=[Parameter("model_file", value=str(model_file)),
                                                        Parameter("bag", value=str(bag)),
                                                        Parameter("path_points", value=400)]),
                 PathGeneratorNode(namespace="live", parameter_overrides=[
                     Parameter("model_file", value=str(model_file))])]
        probe = rclpy.create_node("learning_probe")
        executor = SingleThreadedExecutor()
        for node in (*nodes, probe):
            executor.add_node(node)
        paths = []
        probe.create_subscription(PathMsg, "/path/generated", paths.append, LATCHED_QOS)
        answers = []
        for name in ("/path_generator/generate", "/live/path_generator/generate"):
            client = probe.create_client(Trigger, name)
            assert client.wait_for_service(timeout_sec=5.0)
            future = client.call_async(Trigger.Request())
            end = time.monotonic() + 30.0
            while not future.done() and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            answers.append(future.result())
        end = time.monotonic() + 5.0
        while not paths and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert answers[0].success and "published 400 poses" in answers[0].message, answers[0].message
        # No follower poses yet: the live generator says why it cannot start a path.
        assert not answers[1].success and "pose stream covers" in answers[1].message
        assert len(paths) == 1
        positions, quaternions, stamps, header_s = read_path(paths[0])
        assert paths[0].header.frame_id == "phantom" and header_s == 0.0
        np.testing.assert_allclose(np.diff(stamps), 0.05, atol=1e-6)
        assert not quaternions.any()  # "keep the pad's orientation"
        expected, _ = generate_path(model_file, read_demonstration(bag).xyz_m[:50], 400)
        np.testing.assert_allclose(positions, expected, atol=1e-9)
    finally:
        for node in nodes:
            node.destroy_node()
        probe.destroy_node()
        rclpy.shutdown()
