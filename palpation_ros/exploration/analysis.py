"""The seed-002 analysis of a palpation dataset: per-action benefits, held-out accuracies, the search
comparison (Bayesian Exploration vs grid search) and the figures. Pure numpy/sklearn (+ matplotlib Agg)."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from scipy import stats

from palpation_ros.exploration import framework as fw
from palpation_ros.exploration import small_data
from palpation_ros.exploration.dataset import PalpationDataset
from palpation_ros.figures.files import FigureFiles
from palpation_ros.exploration.small_data import SmallDataConfig


def _pools(ds: PalpationDataset, classes, train_idx, test_idx):
    flat = ds.X.reshape(len(ds.X), -1)
    train, test = {}, {}
    for a in ds.action_ids:
        train[a] = {c: flat[train_idx[(ds.action[train_idx] == a) & (ds.label[train_idx] == c)]] for c in classes}
        sel = test_idx[ds.action[test_idx] == a]
        test[a] = (flat[sel], ds.label[sel])
    return train, test


def _rows(pool: dict, classes) -> tuple[np.ndarray, np.ndarray]:
    """One action's training pool ``{class: (n, D) rows}`` as (X, labels), the classes in order."""
    return (np.concatenate([pool[c] for c in classes]),
            np.repeat(np.asarray(classes), [len(pool[c]) for c in classes]))


def analyse(ds: PalpationDataset, train_fraction: float = 0.6, seed: int = 0, plots: str | Path | None = None,
            iterations: int | None = None, protocol: str = "auto", small: SmallDataConfig = SmallDataConfig(),
            rest_samples: int | None = None) -> dict:
    """Everything ``palpation explore`` reports, as a JSON-ready dict (see the CLI for the keys).

    ``protocol``: both rank the actions by B^u of their PDFs fitted on the training palpations; 'split'
    is the seed's 60/40 protocol, 'small' adds the variance prior and reports each action's
    cross-validated B^u and balanced accuracy beside it (``small_data.py``), 'auto' picks 'small' when
    an action has fewer than ``small.small_below`` training palpations of a class.
    ``rest_samples``: leading samples at rest to remove each palpation's baseline with (default: the
    dataset's own, see ``PalpationDataset.without_baseline``).

    BLAS runs single-threaded here: the matrices are tiny (tens of rows), and on this shared 2-core
    machine a multi-threaded OpenBLAS spinning against another process made one SVD 300× slower.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        result = _analyse(ds.without_baseline(rest_samples), train_fraction, seed, plots, iterations, protocol, small)
    result["rest_samples"] = ds.rest_samples if rest_samples is None else int(rest_samples)
    return result


def _analyse(ds, train_fraction, seed, plots, iterations, requested_protocol, small) -> dict:
    classes = ds.classes
    train_idx, test_idx = fw.split_indices(ds.label, ds.action, train_fraction, seed)
    train, test = _pools(ds, classes, train_idx, test_idx)
    noise = fw.sensor_noise_variance(ds.X[train_idx])
    usable = [a for a in ds.action_ids  # an action without a training palpation of every class or a test row is skipped
              if min(len(train[a][c]) for c in classes) >= 1 and len(test[a][1]) > 0]
    if not usable:
        raise ValueError("no action has training and held-out palpations of every class "
                         "(each (class, action) needs >= 2 palpations)")
    protocol = small_data.choose_protocol(
        requested_protocol, min(len(train[a][c]) for a in usable for c in classes), small)
    rows = {a: _rows(train[a], classes) for a in usable}
    prior = small_data.variance_prior(rows.values(), classes, noise, small) if protocol == "small" \
        else fw.VariancePrior()
    actions, models = [], {}
    for a in usable:
        counts = [len(train[a][c]) for c in classes]
        X, y = rows[a]
        model = models[a] = fw.ActionModel.fit(X, y, classes, noise, prior)
        bu = model.benefit()
        entry = {"action": fw.action_id(a), "benefit": bu, "confidence": float(fw.confidence(bu)),
                 "accuracy": fw.accuracy(test[a][1], model.predict(test[a][0])),
                 "train_per_class": int(min(counts)), "test": int(len(test[a][1]))}
        if protocol == "small":  # reported beside the pick, not ranked by: see small_data.py
            cv = small_data.cross_validated(X, y, classes, noise, small, seed, prior)
            entry.update(cv_benefit=cv["benefit"], cv_confidence=cv["confidence"],
                         cv_balanced_accuracy=cv["balanced_accuracy"], cv=cv["scheme"])
        if ds.action_params is not None:
            entry["params"] = [float(v) for v in ds.action_params[a]]
            entry["active_parameters"] = int(np.count_nonzero(ds.action_params[a]))
        actions.append(entry)
    top_index = max(range(len(actions)), key=lambda i: actions[i]["benefit"])
    top, top_id = actions[top_index], usable[top_index]
    held_out = small_data.held_out_report(test[top_id][1], models[top_id].predict(test[top_id][0]),
                                          np.repeat(classes, [len(train[top_id][c]) for c in classes]), classes)
    bayes = fw.bayesian_exploration(train, test, classes, usable, iterations, seed=seed, noise_variance=noise,
                                    prior=prior)
    grid = fw.grid_search(train, test, classes, usable, iterations, noise_variance=noise, prior=prior)
    result = {
        "classes": classes, "palpations": int(len(ds.X)), "time_samples": int(ds.X.shape[1]),
        "taxels": int(ds.X.shape[2]), "train_fraction": train_fraction, "seed": seed,
        "protocol": protocol, "sensor_noise_sd": float(np.sqrt(noise)),
        "best_action": top["action"], "best_accuracy": top["accuracy"], "best_benefit": top["benefit"],
        "best_confidence": top["confidence"], "best_held_out": held_out,
        "highest_accuracy": max(e["accuracy"] for e in actions),
        "average_accuracy": float(np.mean([e["accuracy"] for e in actions])),
        "iterations_to_best": {"bayesian": bayes.iterations_to_best, "grid": grid.iterations_to_best},
        "search": {"bayesian": bayes.as_dict(), "grid": grid.as_dict()},
        "actions": actions,
    }
    if ds.action_params is not None:
        by_n: dict = {}
        for e in actions:
            by_n.setdefault(e["active_parameters"], []).append(e["accuracy"])
        result["accuracy_by_active_parameters"] = {str(k): float(np.mean(v)) for k, v in sorted(by_n.items())}
        # Fig. 4b's trend over every action, not the group means: the 0- and 6-parameter groups hold
        # one action each.
        n_active, accuracies = ([e[k] for e in actions] for k in ("active_parameters", "accuracy"))
        if np.ptp(n_active) > 0 and np.ptp(accuracies) > 0:
            rank = stats.spearmanr(n_active, accuracies)
            result["active_parameters_spearman"] = {"rho": float(rank.statistic), "p": float(rank.pvalue)}
    if protocol == "small":
        result.update(prior_strength=prior.strength, shared_prior_strength=prior.shared_strength,
                      shared_variance=prior.shared_variance, cv=top["cv"])
    result["training_samples_curve"] = _samples_curve(train, test, classes, usable, noise, prior)
    result["class_pairs"] = _pairs(ds, train_fraction, seed, noise, prior)
    if plots:
        result["plots"] = write_plots(result, bayes, grid, Path(plots))
    return result


def across_splits(results: list[dict]) -> dict:
    """The two searches over several random train / held-out splits: ``analyse`` results, one per seed.

    With a few held-out palpations per class the iterations one split needs are noisy: the grid's early
    top action can hit the final accuracy by chance and keep it. The medians over splits, their ratio
    and the share of splits where Bayesian Exploration settles sooner are the figures to compare.
    """
    runs = [{"seed": r["seed"], "best_action": r["best_action"], "best_accuracy": r["best_accuracy"],
             "majority_accuracy": r["best_held_out"]["majority_accuracy"],
             "wilson_95": r["best_held_out"]["wilson_95"],
             "iterations_to_best": r["iterations_to_best"]} for r in results]
    bayes = np.array([r["iterations_to_best"]["bayesian"] for r in runs], float)
    grid = np.array([r["iterations_to_best"]["grid"] for r in runs], float)
    grid_median = float(np.median(grid))
    picked, times = np.unique(np.array([str(r["best_action"]) for r in runs]), return_counts=True)
    return {"runs": runs, "protocol": results[0]["protocol"], "bayesian_median": float(np.median(bayes)),
            "grid_median": grid_median,
            "median_ratio": float(np.median(bayes) / grid_median) if grid_median > 0 else None,
            "bayesian_sooner_share": float(np.mean(bayes < grid)),
            "best_accuracy_mean": float(np.mean([r["best_accuracy"] for r in runs])),
            "majority_accuracy_mean": float(np.mean([r["majority_accuracy"] for r in runs])),
            "beats_majority_share": float(np.mean([r["best_accuracy"] > r["majority_accuracy"] for r in runs])),
            "picked": {str(a): int(n) for a, n in sorted(zip(picked, times), key=lambda p: -p[1])}}


def _samples_curve(train, test, classes, usable, noise_variance, prior) -> list:
    """Seed Fig. 5: highest accuracy over actions and mean ± SD confidence vs training samples per class."""
    n_max = min(len(train[a][c]) for a in usable for c in classes)
    rows = []
    for n in range(1, n_max + 1):
        accs, confs = [], []
        for a in usable:
            model = fw.ActionModel.fit(*_rows({c: train[a][c][:n] for c in classes}, classes), classes,
                                       noise_variance, prior)
            accs.append(fw.accuracy(test[a][1], model.predict(test[a][0])))
            confs.append(float(fw.confidence(model.benefit())))
        rows.append({"samples": n, "highest_accuracy": max(accs), "mean_accuracy": float(np.mean(accs)),
                     "confidence_mean": float(np.mean(confs)), "confidence_sd": float(np.std(confs))})
    return rows


def _pairs(ds: PalpationDataset, train_fraction, seed, noise_variance, prior) -> list:
    """Seed Table 3: highest and average held-out accuracy over actions for each pair of classes."""
    out = []
    for pair in itertools.combinations(ds.classes, 2):
        sub = ds.select_classes(pair)
        tr, te = fw.split_indices(sub.label, sub.action, train_fraction, seed)
        train, test = _pools(sub, list(pair), tr, te)
        accs = []
        for a in sub.action_ids:
            counts = [len(train[a][c]) for c in pair]
            if min(counts) < 1 or len(test[a][1]) == 0:
                continue
            model = fw.ActionModel.fit(*_rows(train[a], pair), pair, noise_variance, prior)
            accs.append(fw.accuracy(test[a][1], model.predict(test[a][0])))
        out.append({"classes": list(pair), "highest_accuracy": max(accs), "average_accuracy": float(np.mean(accs))})
    return out


def write_plots(result: dict, bayes, grid, out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = FigureFiles(out)
    save = figures.save

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.axvspan(0, bayes.initial_pass, color="0.9", label="initial pass (every action once)")
    for s, colour in ((bayes, "C0"), (grid, "C1")):
        ax.plot(np.arange(1, len(s.accuracy) + 1), s.accuracy, colour,
                label=f"{s.method}: settled at {s.final_accuracy:.2f} after {s.iterations_to_best} iterations")
        ax.axvline(s.initial_pass + s.iterations_to_best, color=colour, ls=":")
    ax.set_xlabel("palpation iteration (the initial pass included)")
    ax.set_ylabel("held-out accuracy of the top action (B^u)")
    ax.set_title("Bayesian Exploration vs grid search (seed Fig. 6)")
    ax.legend()
    save(fig, "search_accuracy.png")

    ranked = sorted(result["actions"], key=lambda e: -e["benefit"])
    fig, ax = plt.subplots(figsize=(max(6, 0.15 * len(ranked)), 4))
    x = np.arange(len(ranked))
    ax.bar(x, [e["benefit"] for e in ranked], color="C0", label="B^u")
    ax.plot(x, [e["accuracy"] for e in ranked], "C3.", label="held-out accuracy")
    ax.set_xticks(x[:: max(1, len(x) // 16)], [str(ranked[i]["action"]) for i in x[:: max(1, len(x) // 16)]])
    ax.set_xlabel("action (ranked by B^u)")
    ax.set_ylim(0, 1.05)
    ax.legend()
    ax.set_title("Benefit ranking")
    save(fig, "benefit_ranking.png")

    curve = result["training_samples_curve"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.5))
    n = [r["samples"] for r in curve]
    a1.plot(n, [r["highest_accuracy"] for r in curve], "o-", label="highest")
    a1.plot(n, [r["mean_accuracy"] for r in curve], "s--", label="mean")
    a1.set_xlabel("training samples per (class, action)")
    a1.set_ylabel("held-out accuracy")
    a1.legend()
    a2.errorbar(n, [r["confidence_mean"] for r in curve], yerr=[r["confidence_sd"] for r in curve], fmt="o-")
    a2.set_xlabel("training samples per (class, action)")
    a2.set_ylabel("confidence ζ")
    fig.suptitle("Accuracy and confidence vs training samples (seed Fig. 5)")
    save(fig, "training_samples.png")

    if "accuracy_by_active_parameters" in result:
        by = result["accuracy_by_active_parameters"]
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.bar([int(k) for k in by], list(by.values()))
        ax.axhline(1.0 / len(result["classes"]), color="k", ls=":", label="chance")
        ax.set_xlabel("active motion parameters")
        ax.set_ylabel("average held-out accuracy")
        ax.set_title("Accuracy vs action complexity (seed Fig. 4b)")
        ax.legend()
        save(fig, "active_parameters.png")

    rows = [(" vs ".join(p["classes"]), p["highest_accuracy"], p["average_accuracy"]) for p in result["class_pairs"]]
    if len(result["classes"]) > 2:
        rows.append((" vs ".join(result["classes"]), result["highest_accuracy"], result["average_accuracy"]))
    fig, ax = plt.subplots(figsize=(6, 0.5 + 0.4 * len(rows)))
    ax.axis("off")
    table = ax.table(cellText=[[name, f"{hi:.3f}", f"{avg:.3f}"] for name, hi, avg in rows],
                     colLabels=["classes", "highest accuracy", "average accuracy"], loc="center", cellLoc="center")
    table.scale(1.0, 1.4)
    ax.set_title(f"Held-out accuracy over {len(result['actions'])} actions (seed Table 3)")
    save(fig, "class_pairs.png")
    return figures.paths


def synthetic_dataset(n_actions=8, classes=("10mm", "none"), samples=10, T=35, K=24, seed=0) -> PalpationDataset:
    """A small made-up dataset (for tests and demos): action a separates the classes by ``a``·noise."""
    rng = np.random.default_rng(seed)
    base = np.sin(np.linspace(0, np.pi, T))[:, None] * np.ones(K)[None, :]
    X, act, lab = [], [], []
    for a in range(n_actions):
        for ci, c in enumerate(classes):
            for _ in range(samples):
                X.append(base * (1.0 + 0.3 * a * ci) + 0.2 * rng.standard_normal((T, K)) * base.max()
                         + 0.1 * rng.standard_normal() * base)
                act.append(a)
                lab.append(c)
    return PalpationDataset(np.array(X), np.array(act), np.array(lab))
