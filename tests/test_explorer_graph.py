"""The explorer over real DDS: ``palpation launch explore`` (tactile_sensor, follower_arm in replay mode,
explorer) palpates Training Phantom 2, and what its skin felt agrees with the in-process rig's palpations
of the same plans (same sites, same placement jitter), plus the library pieces the node is built from.

The module's graph uses its own ROS_DOMAIN_ID (tests/domains.py).
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from palpation_ros.exploration.actions import ExplorerConfig, on_off_actions
from palpation_ros.exploration.dataset import load_dataset
from palpation_ros.exploration.plan import palpation_rng, plan_palpation
from palpation_ros.exploration.rig import generate_dataset
from palpation_ros.exploration.session import ExplorationRun, palpation_tasks, readings_at
from palpation_ros.phantoms.phantom import Phantom

from domains import domain_id

DOMAIN_ID = domain_id(__name__)
PHANTOM = "training_phantom_2"
CLASSES = ["5mm", "none"]
ACTIONS = [0, 4]      # the static press and the deep press (A_z ≈ 10 mm held)
SAMPLES = 2          # per (action, class): 8 palpations in all
DOWN = np.diag([1.0, -1.0, -1.0])  # pad pointing down


def test_plan_descends_presses_acts_and_retreats():
    cfg = ExplorerConfig.load()
    phantom = Phantom.load(PHANTOM)
    site = next(s for s in phantom.sites if s.label == "5mm")
    plan = plan_palpation(phantom, site, on_off_actions(cfg)[4], cfg, DOWN, palpation_rng(0, 4, 0, 0))
    again = plan_palpation(phantom, site, on_off_actions(cfg)[4], cfg, DOWN, palpation_rng(0, 4, 0, 0))
    np.testing.assert_array_equal(plan.surface_m, again.surface_m)   # the same jitter wherever it runs
    z = lambda t: plan.pose(t)[0][2] - plan.surface_m[2]
    assert z(0.0) == pytest.approx(cfg.approach_height_m)
    assert z(plan.action_start_s) == pytest.approx(-plan.press_m - on_off_actions(cfg)[4][2])
    assert z(plan.end_s) == pytest.approx(cfg.retreat_height_m)
    path = plan.timed_path(cfg.path_period_s)
    assert path.duration_s >= plan.end_s and np.allclose(np.diff(path.times_s), cfg.path_period_s)
    assert plan.sample_times_s[0] == plan.action_start_s and plan.sample_times_s[-1] == pytest.approx(plan.action_end_s)
    assert len(plan.sample_times_s) == cfg.time_samples
    np.testing.assert_array_equal(plan.down, DOWN)  # a flat site: nothing turns
    with pytest.raises(ValueError, match="period_s"):
        plan.timed_path(0.0)


def test_plan_on_a_curved_phantom_faces_the_surface():
    cfg = ExplorerConfig.load()
    dome = Phantom.load("breast_dome")
    static = on_off_actions(cfg)[0]
    for site in dome.sites:
        plan = plan_palpation(dome, site, static, cfg, DOWN, palpation_rng(0, 0, 0, 0))
        normal = dome.surface_normal_world(plan.surface_m[:2])[0]
        assert np.degrees(np.arccos(normal[2])) > 20.0  # the sites sit on the slopes
        start, rotation = plan.pose(plan.action_start_s)
        np.testing.assert_allclose(rotation[:, 2], -normal, atol=1e-9)  # the pad's z (down at ready) into the surface
        np.testing.assert_allclose(start, plan.surface_m - plan.press_m * normal, atol=1e-9)
        above, _ = plan.pose(0.0)
        np.testing.assert_allclose(above, plan.surface_m + cfg.approach_height_m * normal, atol=1e-9)


def test_readings_are_taken_nearest_each_sample_time_and_a_stalled_stream_is_an_error():
    times = np.arange(0.0, 1.0, 0.01)
    values = times[:, None] * np.ones((1, 2))
    picked = readings_at(times, values, np.array([0.104, 0.5, 0.996]), 0.05)
    np.testing.assert_allclose(picked[:, 0], [0.10, 0.50, 0.99])
    with pytest.raises(ValueError, match="within 50 ms"):
        readings_at(times, values, np.array([0.5, 1.2]), 0.05)
    with pytest.raises(ValueError, match="no tactile reading"):
        readings_at(np.array([]), np.zeros((0, 2)), np.array([0.5]), 0.05)


def test_run_orders_the_palpations_as_the_in_process_generation_and_checks_its_input():
    phantom = Phantom.load(PHANTOM)
    cfg = ExplorerConfig.load(samples=2)
    run = ExplorationRun(phantom, cfg, CLASSES, ACTIONS, DOWN)
    assert [(t.action, t.label, t.sample) for t in run.tasks] == [
        (a, c, j) for a in ACTIONS for c in CLASSES for j in range(2)]
    assert run.tasks == palpation_tasks(phantom, CLASSES, ACTIONS, 2)
    with pytest.raises(ValueError, match="time samples"):
        run.record(np.zeros((3, 24)), False)
    with pytest.raises(ValueError, match="no site labelled 'nope'"):
        ExplorationRun(phantom, cfg, ["5mm", "nope"], ACTIONS, DOWN)
    with pytest.raises(ValueError, match="two classes"):
        ExplorationRun(phantom, cfg, ["5mm"], ACTIONS, DOWN)
    with pytest.raises(ValueError, match=r"phantom 'silicone_block' gives \['lump'\].*--phantom training_phantom_2"):
        ExplorationRun(Phantom.load("silicone_block"), cfg, ["lump"], ACTIONS, DOWN)  # the default phantom


def test_the_graph_feels_what_the_in_process_rig_feels(tmp_path):
    result_file, dataset_file = tmp_path / "result.json", tmp_path / "graph.npz"
    cmd = [sys.executable, "-m", "palpation_ros.cli.main", "launch", "explore", "--phantom", PHANTOM,
           "--classes", ",".join(CLASSES), "--actions", ",".join(map(str, ACTIONS)), "--samples", str(SAMPLES),
           "--result", str(result_file), "--save", str(dataset_file), "--domain-id", str(DOMAIN_ID),
           "--log-dir", str(tmp_path / "logs"), "--duration", "400"]
    cfg = ExplorerConfig.load()
    with ThreadPoolExecutor(1) as pool:
        # The in-process rig palpates the same plans meanwhile, on the core the graph leaves: it is
        # deterministic, and the graph's loops run at their loop_nice (-10), ahead of this process.
        in_process = pool.submit(generate_dataset, PHANTOM, on_off_actions(cfg), CLASSES, SAMPLES, cfg,
                                 action_ids=ACTIONS, seed=cfg.seed, progress=False)
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 400
            while not result_file.exists() and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.5)
            time.sleep(0.5)  # the result file is written at once; let the node log its line
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=60)
    local, _ = in_process.result()
    assert result_file.exists(), f"no result from the explorer:\n{out[-3000:]}\n{err[-3000:]}"
    assert proc.returncode == 0, err[-3000:]
    assert f"result: {len(ACTIONS) * len(CLASSES) * SAMPLES} palpations" in out
    result = json.loads(result_file.read_text())
    assert result["palpations"] == len(ACTIONS) * len(CLASSES) * SAMPLES and result["aborted"] == 0
    assert {"best_action", "best_accuracy", "iterations_to_best", "actions"} <= result.keys()

    graph = load_dataset(dataset_file)
    np.testing.assert_array_equal(graph.action, local.action)
    np.testing.assert_array_equal(graph.label, local.label)
    g, l = graph.X.sum(axis=2), local.X.sum(axis=2)   # (palpations, time samples) total normal force (N)
    # Same plan, same contact model and the same replay law: what differs is the follower's 1 ms tick
    # against the rig's 2 ms, its approach from the previous site against the rig's placed start, the
    # skin's own noise draws (4 mN per taxel, 2 % of a static press's total once summed over 24 taxels)
    # and the sample timing (100 Hz skin: ±5 ms). Each palpation's mean force agrees within 5 % (measured:
    # within 2 %), while the classes differ by 15-25 % (Training Phantom 2, seed 002's 5 mm). Sample by
    # sample the series differ more and are not compared: the press rings for the first ~0.5 s after
    # the descent, and a few milliseconds of timing (or a stalled follower on a loaded machine) shift
    # that ringing's phase (measured 8-28 % RMS of the mean over a static press, < 1 % over a deep one).
    mean_g, mean_l = g.mean(axis=1), l.mean(axis=1)
    print(f"mean force: graph vs in process within {np.max(np.abs(mean_g - mean_l) / mean_l):.1%}")
    assert np.max(np.abs(mean_g - mean_l) / mean_l) < 0.05, (mean_g, mean_l)
    # the same class separation: the 5 mm inclusion's extra force under each action, graph vs in process
    for a in ACTIONS:
        ratio = {}
        for name, ds, m in (("graph", graph, mean_g), ("local", local, mean_l)):
            sel = ds.action == a
            ratio[name] = m[sel & (ds.label == "5mm")].mean() / m[sel & (ds.label == "none")].mean()
        print(f"action {a}: 5 mm / none, graph {ratio['graph']:.3f}, in process {ratio['local']:.3f}")
        assert ratio["local"] > 1.1 and abs(ratio["graph"] - ratio["local"]) < 0.05, (a, ratio)
