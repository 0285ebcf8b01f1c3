"""Exploration on a foreign lab's small, imbalanced recordings (issue 15): action names, the baseline of
raw counts, the small-data protocol on the foreign-like synthetic set, the Wilson interval, and
identical datasets whatever the number of worker processes."""
import json
import subprocess
import sys

import numpy as np
import pytest

from palpation_ros.exploration import framework as fw
from palpation_ros.exploration import small_data
from palpation_ros.exploration.analysis import across_splits, analyse, synthetic_dataset
from palpation_ros.exploration.dataset import DatasetError, PalpationDataset, load_dataset
from palpation_ros.exploration.foreign_set import BEST_ACTION_NAME, DEEP_PRESS, foreign_like_dataset

SPLITS = 20


@pytest.fixture(scope="module")
def foreign():
    """The foreign-like set (named actions) and the same palpations with the on/off action ids."""
    named = foreign_like_dataset(seed=0)
    ids = foreign_like_dataset(seed=0, named_actions=False)
    return named, ids


def test_the_foreign_like_set_is_built_like_the_foreign_recordings(foreign):
    named, ids = foreign
    assert named.X.shape == (17 * 16, 35, 7) and named.rest_samples == 5
    assert np.array_equal(named.X, ids.X) and np.array_equal(named.label, ids.label)
    for a in named.action_ids:
        labels = named.label[named.action == a]
        assert len(labels) == 16 and np.sum(labels == "10mm") == 4             # 1:3
    assert named.X.min() > 1000 and np.all(named.X == np.round(named.X))     # raw counts in the thousands
    rest = named.X[:, :5, :].mean(axis=1)                                    # (palpation, taxel) offsets
    assert np.std(rest[:, 0]) > 100                                          # differ palpation to palpation
    from palpation_ros.exploration.actions import describe

    assert describe(ids.action_params[DEEP_PRESS]).startswith("A_z=")        # the on/off action 4: A_z held


def test_string_and_integer_action_ids_and_the_report_keeps_the_names(tmp_path, foreign, capsys):
    named, ids = foreign
    for ds, name in ((named, "named.npz"), (ids, "ids.npz")):
        path = ds.save(tmp_path / name)
        back = load_dataset(path)
        assert back.action_ids == ds.action_ids and back.rest_samples == 5
    assert load_dataset(tmp_path / "named.npz").action.dtype.kind == "U"
    assert load_dataset(tmp_path / "ids.npz").action_ids[:3] == [0, 1, 2]
    out = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "explore", "--dataset",
                          str(tmp_path / "named.npz"), "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert sorted(e["action"] for e in result["actions"]) == named.action_ids
    assert result["best_action"] == BEST_ACTION_NAME and result["protocol"] == "small"
    assert all(isinstance(a, str) for a in result["search"]["bayesian"]["actions"])
    from palpation_ros.cli.explore import _print_summary

    _print_summary(result)
    text = capsys.readouterr().out
    assert f"best action {BEST_ACTION_NAME} (top by B^u with the variance prior)" in text
    assert "95 % Wilson" in text and "majority class 'none'" in text and "first 5 samples" in text
    # a named action with per-id parameters, or an empty name, is refused naming the field
    bad = {"X": np.zeros((4, 5, 2)), "action": np.array(["a", "a", "b", "b"]), "label": np.array(["x", "y"] * 2)}
    np.savez(tmp_path / "bad.npz", **bad, action_params=np.zeros((2, 6)))
    with pytest.raises(DatasetError, match="field 'action_params'"):
        load_dataset(tmp_path / "bad.npz")
    np.savez(tmp_path / "empty.npz", **{**bad, "action": np.array(["a", "", "b", "b"])})
    with pytest.raises(DatasetError, match="field 'action'"):
        load_dataset(tmp_path / "empty.npz")


def test_rest_window_baseline_removes_each_palpations_offset():
    rng = np.random.default_rng(0)
    signal = np.r_[np.zeros(4), np.linspace(0.0, 300.0, 16)][None, :, None] * rng.uniform(0.5, 1.5, (6, 1, 3))
    offsets = rng.uniform(2000.0, 5000.0, (6, 1, 3))
    ds = PalpationDataset(offsets + signal, np.arange(6) % 2, np.array(["a", "a", "b", "b", "a", "b"]), rest_samples=4)
    clean = ds.without_baseline()
    assert clean.X.shape == (6, 16, 3) and clean.rest_samples == 0
    assert np.allclose(clean.X, signal[:, 4:, :])
    with pytest.raises(DatasetError, match="rest_samples"):
        ds.without_baseline(18)  # fewer than 3 samples left


def test_variance_prior_shrinks_a_two_palpation_class_towards_the_pooled_variance():
    w = np.r_[0.0, 0.1, 5.0 + np.array([-2.0, -1.0, 0.0, 1.0, 2.0, -1.5, 1.5])]
    X = w[:, None] * np.ones((1, 4))   # one direction, so PC1 is w up to sign and a constant
    y = np.array(["rare"] * 2 + ["common"] * 7)
    raw = fw.ActionModel.fit(X, y, ["rare", "common"])
    shrunk = fw.ActionModel.fit(X, y, ["rare", "common"], prior=fw.VariancePrior(4.0))
    projected = shrunk.project(X)
    rare, common = np.var(projected[:2], ddof=1), np.var(projected[2:], ddof=1)
    pooled = (rare * 1 + common * 6) / 7
    assert shrunk.variances[0] == pytest.approx((rare * 1 + 4.0 * pooled) / 5)
    assert shrunk.variances[1] == pytest.approx((common * 6 + 4.0 * pooled) / 10)
    assert raw.variances[0] < shrunk.variances[0] < pooled   # unshrunk: its two palpations' spread (floored)
    assert np.allclose(shrunk.means, raw.means)


def test_shared_prior_moderates_the_pooled_variance_towards_the_actions_mean():
    w = np.r_[0.0, 0.1, 5.0 + np.array([-2.0, -1.0, 0.0, 1.0, 2.0, -1.5, 1.5])]
    X = w[:, None] * np.ones((1, 4))
    y = np.array(["rare"] * 2 + ["common"] * 7)
    alone = fw.ActionModel.fit(X, y, ["rare", "common"], prior=fw.VariancePrior(4.0))
    shared = fw.ActionModel.fit(X, y, ["rare", "common"], prior=fw.VariancePrior(4.0, 100.0, 16.0))
    pooled = alone.pooled_variance
    moderated = (7 * pooled + 16.0 * 100.0) / (7 + 16.0)
    squares = alone.variances * (np.array([1, 6]) + 4.0) - 4.0 * pooled   # (n_k − 1) s²_k, back from the fit
    assert shared.variances == pytest.approx((squares + 4.0 * moderated) / (np.array([1, 6]) + 4.0))
    assert shared.pooled_variance == pytest.approx(pooled) and np.all(shared.variances > alone.variances)
    assert shared.benefit() < alone.benefit()   # a spread wider than its own palpations show: less separated
    with pytest.raises(ValueError, match="VariancePrior"):
        fw.VariancePrior(4.0, -1.0, 16.0)


def test_shared_prior_mends_the_lucky_light_press():
    """Set 10 of the foreign-like check, the one the per-action prior did worst on (docs/exploration.md):
    in 9 of its 20 splits a light press's two training nodule palpations lay together and clear of its
    inclusion-free ones, tighter than the deep press's, whose press depth spreads more; that light
    press then scored 4-5 / 7 held out. Moderated towards the actions' mean spread, the deep press is
    picked in 20 of 20."""
    named = foreign_like_dataset(seed=10)
    picks = {}
    for strength in (0.0, 16.0):
        runs = [analyse(named, seed=s, iterations=17, small=small_data.SmallDataConfig(shared_prior_strength=strength))
                for s in range(10, 30)]
        picks[strength] = across_splits(runs)
    assert picks[0.0]["picked"][BEST_ACTION_NAME] <= 14 and picks[0.0]["beats_majority_share"] <= 0.75
    assert picks[16.0]["picked"][BEST_ACTION_NAME] >= 19 and picks[16.0]["beats_majority_share"] >= 0.9
    assert picks[16.0]["best_accuracy_mean"] >= 0.95


def test_wilson_interval_numbers():
    assert small_data.wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)  # the textbook case
    low, high = small_data.wilson_interval(7, 7)
    assert high == pytest.approx(1.0) and low == pytest.approx(7 / (7 + 1.959964 ** 2), abs=1e-6)
    for k, n in ((0, 7), (3, 7), (6, 7), (14, 16)):
        p, z = k / n, 1.959963985
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        assert small_data.wilson_interval(k, n) == pytest.approx((centre - half, centre + half), abs=1e-9)
    with pytest.raises(ValueError):
        small_data.wilson_interval(8, 7)
    report = small_data.held_out_report(["none"] * 5 + ["10mm"] * 2, ["none"] * 5 + ["10mm", "none"],
                                        ["none"] * 7 + ["10mm"] * 2, ["10mm", "none"])
    assert report["majority_class"] == "none" and report["majority_accuracy"] == pytest.approx(5 / 7)
    assert report["accuracy"] == pytest.approx(6 / 7) and report["beats_majority"]
    assert report["balanced_accuracy"] == pytest.approx(0.75)


@pytest.fixture(scope="module")
def small_splits(foreign):
    """The small-data protocol on 20 random 60/40 splits of the foreign-like set (2 nodule palpations a
    training action, 7 held out: 2 nodule, 5 inclusion-free)."""
    named, _ = foreign
    return [analyse(named, seed=s) for s in range(SPLITS)]


def test_small_data_protocol_finds_the_known_best_action(foreign, small_splits):
    """Measured (docs/exploration.md): the split protocol on the raw counts picks the deep press in 0 of
    20 splits (held-out 0.69 on average, majority 0.714); the small-data protocol with the baseline
    removed picks it in 20, averages 1.000 and beats the majority in 20 (without the shared variance
    prior: 17, 0.921, 17; ranked by cross-validated B^u: 15, 0.893, 15). Issue 15's target: a mean of
    0.85 and the majority beaten in 90 % of the splits."""
    named, _ = foreign
    results = small_splits
    assert {r["protocol"] for r in results} == {"small"}
    summary = across_splits(results)
    assert summary["picked"][BEST_ACTION_NAME] >= 19
    assert summary["best_accuracy_mean"] >= 0.95
    assert summary["best_accuracy_mean"] > summary["majority_accuracy_mean"] + 0.2
    assert summary["beats_majority_share"] >= 0.9
    held = results[0]["best_held_out"]
    assert held["held_out"] == 7 and 0 < held["wilson_95"][0] <= held["accuracy"] <= held["wilson_95"][1] <= 1
    # the cross-validated figures are still reported, beside the ranking
    assert all(0 < e["cv_benefit"] <= 1 and 0 <= e["cv_balanced_accuracy"] <= 1 for e in results[0]["actions"])
    # today's protocol on the same raw counts: the offsets hide the deep press
    before = [analyse(named, seed=s, protocol="split", rest_samples=0) for s in range(5)]
    assert sum(r["best_action"] == BEST_ACTION_NAME for r in before) <= 1
    assert np.mean([r["best_accuracy"] for r in before]) < summary["best_accuracy_mean"] - 0.1


def test_a_split_lost_to_the_majority_is_a_wrong_pick_not_the_seven_held_out(small_splits):
    """7 held-out palpations move the accuracy in steps of 1/7 and beating 5/7 needs 6/7; the deep press
    gets that in every split, so a split lost to the majority is one where another action was picked
    (docs/exploration.md: an oracle picking the deep press beats the majority in 160 of 160 splits)."""
    for r in small_splits:
        deep = next(e for e in r["actions"] if e["action"] == BEST_ACTION_NAME)
        assert deep["accuracy"] > r["best_held_out"]["majority_accuracy"]
        if not r["best_held_out"]["beats_majority"]:
            assert r["best_action"] != BEST_ACTION_NAME


def test_the_protocol_is_chosen_by_the_data():
    big, small = synthetic_dataset(n_actions=3, samples=10), synthetic_dataset(n_actions=3, samples=6)
    assert analyse(big)["protocol"] == "split"     # 6 training palpations a class: the seed's protocol
    assert analyse(small)["protocol"] == "small"   # 4
    assert analyse(small, protocol="split")["protocol"] == "split"
    tiny = synthetic_dataset(n_actions=3, samples=2)
    assert analyse(tiny)["protocol"] == "split"    # 1: nothing to cross-validate
    with pytest.raises(ValueError, match="at least 2"):
        analyse(tiny, protocol="small")


def test_two_workers_palpate_exactly_what_one_does(tmp_path):
    runs = {}
    for workers in (1, 2):
        save = tmp_path / f"w{workers}.npz"
        out = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "explore", "--sim", "training_phantom_1",
                              "--samples", "2", "--actions", "0,63", "--workers", str(workers), "--json",
                              "--no-progress", "--save", str(save)], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        assert json.loads(out.stdout)["generation"]["workers"] == workers
        runs[workers] = np.load(save)
    assert np.array_equal(runs[1]["X"], runs[2]["X"])
    assert np.array_equal(runs[1]["max_force_n"], runs[2]["max_force_n"])


def test_workers_default_to_both_cores():
    import os

    from palpation_ros.exploration.actions import ExplorerConfig

    assert ExplorerConfig.load().workers == min(2, os.cpu_count())
    assert ExplorerConfig.load(workers=1).workers == 1
    with pytest.raises(ValueError, match="workers"):
        ExplorerConfig(workers=-1)

