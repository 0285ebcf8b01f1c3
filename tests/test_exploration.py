"""Seed 002's framework on real numpy/scipy/sklearn, the dataset format, the CLI and one simulated palpation."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import integrate, stats

from palpation_ros.exploration import framework as fw
from palpation_ros.exploration.analysis import synthetic_dataset
from palpation_ros.exploration.dataset import DatasetError, load_dataset

from conftest import finished


@pytest.mark.parametrize("mu1,var1,mu2,var2", [(0.0, 1.0, 0.0, 1.0), (0.0, 1.0, 1.5, 0.25), (-2.0, 0.3, 1.0, 4.0)])
def test_bhattacharyya_matches_closed_form_and_numeric_integral(mu1, var1, mu2, var2):
    bc = float(fw.bhattacharyya_coefficient(mu1, var1, mu2, var2))
    s1, s2 = np.sqrt(var1), np.sqrt(var2)
    closed = np.sqrt(2 * s1 * s2 / (var1 + var2)) * np.exp(-(mu1 - mu2) ** 2 / (4 * (var1 + var2)))
    numeric, _ = integrate.quad(lambda x: np.sqrt(stats.norm.pdf(x, mu1, s1) * stats.norm.pdf(x, mu2, s2)),
                                -np.inf, np.inf)
    assert bc == pytest.approx(closed, rel=1e-12)
    assert bc == pytest.approx(numeric, abs=1e-7)
    if (mu1, var1) == (mu2, var2):
        assert bc == pytest.approx(1.0)


def test_benefit_and_confidence_rise_as_the_class_pdfs_separate():
    separations = np.linspace(0.0, 8.0, 9)
    benefits = [fw.unbiased_benefit(fw.confusion_matrix([0.0, d], [1.0, 1.0])) for d in separations]
    zetas = fw.confidence(np.array(benefits))
    assert benefits[0] == pytest.approx(0.5)           # complete overlap, two equal priors: Σ P² = 1/2
    assert benefits[-1] == pytest.approx(1.0, abs=1e-3)
    assert np.all(np.diff(benefits) > 0)
    assert np.all(np.diff(zetas) > 0)
    # Eq. 5: the biased benefit is discounted by repetition
    assert fw.biased_benefit(0.8, 1) == pytest.approx(0.8)
    assert fw.biased_benefit(0.8, 4) < fw.biased_benefit(0.8, 2) < 0.8


def test_degenerate_class_gets_the_variance_floor():
    rng = np.random.default_rng(0)
    X = np.vstack([np.ones((1, 35 * 24)),                           # class 'a': one palpation
                   np.full((3, 35 * 24), 2.0),                      # class 'b': identical palpations
                   2.0 + 0.1 * rng.standard_normal((5, 35 * 24))])  # class 'c': spread
    y = np.array(["a"] + ["b"] * 3 + ["c"] * 5)
    model = fw.ActionModel.fit(X, y, ["a", "b", "c"])
    assert np.all(model.variances >= model.floor) and model.floor > 0
    assert model.variances[0] == model.floor and model.variances[1] == model.floor
    values = [model.benefit(), *model.psi().ravel(), *model.log_likelihood(X).ravel()]
    assert np.all(np.isfinite(values))
    assert list(model.predict(X[:4])) == ["a", "b", "b", "b"]
    # every palpation identical: the absolute floor still keeps everything finite
    same = fw.ActionModel.fit(np.zeros((4, 10)), np.array(["a", "a", "b", "b"]), ["a", "b"])
    assert same.floor == fw.ABSOLUTE_FLOOR and np.isfinite(same.benefit())
    assert same.benefit() == pytest.approx(0.5)


def test_combined_palpations_and_accuracy():
    rng = np.random.default_rng(1)
    X = np.r_[rng.normal(0, 1, (20, 3)), rng.normal(1.0, 1, (20, 3))]
    y = np.array(["x"] * 20 + ["y"] * 20)
    model = fw.ActionModel.fit(X, y, ["x", "y"])
    single = fw.accuracy(y, model.predict(X))
    assert 0.5 < single < 1.0
    # summing the log-likelihood of ten palpations of the same site beats one palpation
    combined = [fw.classify_combined([model], [rng.normal(m, 1, (10, 3))]) for m in (0.0, 1.0) for _ in range(20)]
    assert fw.accuracy(["x"] * 20 + ["y"] * 20, combined) > single


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("change,field", [
    ({"X": None}, "X"),
    ({"X": np.zeros((4, 35))}, "X"),
    ({"X": np.full((4, 35, 24), np.nan)}, "X"),
    ({"action": np.zeros(3, dtype=int)}, "action"),
    ({"action": np.zeros(4)}, "action"),
    ({"label": None}, "label"),
    ({"label": np.array([1, 2, 1, 2])}, "label"),
    ({"action_params": np.zeros((1, 5))}, "action_params"),
])
def test_malformed_dataset_is_a_clear_error_naming_the_field(tmp_path, change, field):
    arrays = {"X": np.zeros((4, 35, 24)), "action": np.zeros(4, dtype=int), "label": np.array(["a", "b"] * 2)}
    arrays.update(change)
    arrays = {k: v for k, v in arrays.items() if v is not None}
    path = _write(tmp_path / "bad.npz", **arrays)
    with pytest.raises(DatasetError, match=f"field '{field}'"):
        load_dataset(path)


def test_explore_cli_on_a_synthetic_dataset(tmp_path, start_palpation):
    path = synthetic_dataset(n_actions=5, samples=6).save(tmp_path / "syn.npz")
    # The four commands run side by side, each with the four's timeouts summed (120 + 120 + 60 + 60 s).
    as_json = start_palpation("explore", "--dataset", str(path), "--json", "--plots", str(tmp_path / "plots"),
                              "--splits", "3")
    as_text = start_palpation("explore", "--dataset", str(path), "--splits", "2")
    bad = start_palpation("explore", "--dataset", str(path), "--classes", "10mm,nope")
    no_split = start_palpation("explore", "--sim", "training_phantom_1", "--splits", "0")
    result = finished(as_json, timeout=360)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert {"best_action", "best_accuracy", "iterations_to_best", "actions"} <= out.keys()
    assert set(out["iterations_to_best"]) == {"bayesian", "grid"}
    assert len(out["actions"]) == 5
    assert all({"benefit", "confidence", "accuracy"} <= a.keys() for a in out["actions"])
    assert out["best_action"] == max(out["actions"], key=lambda a: a["benefit"])["action"]
    assert out["best_accuracy"] > 0.8        # the synthetic action 4 separates the classes
    assert (tmp_path / "plots" / "search_accuracy.png").stat().st_size > 1000
    splits = out["across_splits"]
    assert [r["seed"] for r in splits["runs"]] == [out["seed"], out["seed"] + 1, out["seed"] + 2]
    assert splits["runs"][0]["iterations_to_best"] == out["iterations_to_best"]  # the first split is the report's
    per_method = {m: [r["iterations_to_best"][m] for r in splits["runs"]] for m in ("bayesian", "grid")}
    assert splits["bayesian_median"] == np.median(per_method["bayesian"])
    assert splits["grid_median"] == np.median(per_method["grid"])
    text = finished(as_text, timeout=360)
    assert text.returncode == 0, text.stderr
    assert "best action" in text.stdout and "over 2 splits: median iterations" in text.stdout
    bad = finished(bad, timeout=360)
    assert bad.returncode == 2 and "nope" in bad.stderr and "Traceback" not in bad.stderr
    no_split = finished(no_split, timeout=360)
    assert no_split.returncode == 2 and "--splits must be >= 1" in no_split.stderr  # before any palpation


def test_simulated_palpation_feels_the_inclusion():
    from palpation_ros.exploration.actions import ExplorerConfig, on_off_actions
    from palpation_ros.exploration.rig import PalpationRig

    cfg = ExplorerConfig.load()
    rig = PalpationRig("training_phantom_1", cfg)
    try:
        action = on_off_actions(cfg)[0]  # static press
        inclusion = rig.palpate(rig.sites("10mm")[1], action, np.random.default_rng(0))
        free = rig.palpate(rig.sites("none")[1], action, np.random.default_rng(0))
    finally:
        rig.close()
    assert inclusion.tactile.shape == free.tactile.shape == (35, 4, 6, 3)
    assert not inclusion.aborted and not free.aborted
    assert 0.5 < free.max_force_n < rig.replay.replay_force_limit_n
    over, beside = inclusion.tactile[..., 0], free.tactile[..., 0]
    # the stiff inclusion under 12 mm of silicone: a little more total normal force and a sharper peak taxel
    assert over.sum(axis=(1, 2))[5:].mean() > 1.1 * beside.sum(axis=(1, 2))[5:].mean()
    assert over.max() > 1.2 * beside.max()


def test_explore_cli_in_simulation_saves_a_dataset(tmp_path):
    save = tmp_path / "sim.npz"
    result = subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "explore", "--sim", "training_phantom_1",
                             "--samples", "3", "--actions", "0,63", "--json", "--no-progress", "--save", str(save)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["classes"] == ["10mm", "none"] and out["palpations"] == 12
    # How fast the rig ran is palpation bench sim's figure; here: it ran and reported a real-time factor.
    assert math.isfinite(out["generation"]["realtime_factor"]) and out["generation"]["realtime_factor"] > 0
    ds = load_dataset(save)
    assert ds.X.shape == (12, 35, 24) and ds.action_params.shape == (64, 6)
    assert sorted(set(ds.action.tolist())) == [0, 63]


def test_bayesian_exploration_spends_its_palpations_on_the_separating_actions():
    # 16 actions, two classes: 14 barely separate them (0.3 SD), actions 14 and 15 do (4 SD)
    rng = np.random.default_rng(3)
    actions, good = list(range(16)), {14, 15}
    shift = {a: (4.0 if a in good else 0.3) for a in actions}
    direction = rng.standard_normal(12)
    pool = lambda a, c, n: (c * shift[a] + rng.standard_normal((n, 1))) * direction + 0.05 * rng.standard_normal((n, 12))
    train = {a: {c: pool(a, i, 12) for i, c in enumerate("xy")} for a in actions}
    test = {a: (np.r_[pool(a, 0, 8), pool(a, 1, 8)], np.array(["x"] * 8 + ["y"] * 8)) for a in actions}
    bayes = fw.bayesian_exploration(train, test, ["x", "y"], actions, seed=0)
    grid = fw.grid_search(train, test, ["x", "y"], actions)
    assert bayes.initial_pass == grid.initial_pass == 16
    assert bayes.actions[:16] == grid.actions[:16] == actions        # the shared initial pass
    # One palpation per class leaves every PDF at its floor, so every B^u starts near 1 and the second
    # pass is in random order; from then on Eq. 5 weighs the benefit against the repetitions.
    after = slice(32, 96)
    share = lambda s: np.mean([a in good for a in s.actions[after]])
    assert share(grid) == pytest.approx(2 / 16)                       # breadth first: each action in turn
    assert share(bayes) > 2 * share(grid)                             # exploits the separating pair
    assert bayes.best_accuracy >= 0.85 and grid.best_accuracy >= 0.85  # 4 SD apart: ~98 % in theory, 16 held out


def test_accuracy_against_active_parameters_is_ranked_over_every_action():
    from palpation_ros.exploration.analysis import analyse
    from palpation_ros.exploration.dataset import PalpationDataset

    # action a separates the classes by a·0.3 of the mean and has its first a parameters active
    ds = synthetic_dataset(n_actions=7, samples=8)
    params = np.array([[0.1] * a + [0.0] * (6 - a) for a in range(7)])
    result = analyse(PalpationDataset(ds.X, ds.action, ds.label, params))
    assert list(result["accuracy_by_active_parameters"]) == [str(a) for a in range(7)]
    rank = result["active_parameters_spearman"]
    assert rank["rho"] > 0.7 and rank["p"] < 0.05
    assert "active_parameters_spearman" not in analyse(ds)  # without action parameters there is no trend
