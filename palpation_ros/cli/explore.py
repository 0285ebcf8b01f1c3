"""``palpation explore``: Bayesian exploration of palpation actions (seed 002) on a dataset or in simulation.

    palpation explore --dataset FILE.npz [--classes A,B] [--json] [--plots DIR] [--seed S] [--splits N]
                      [--protocol auto|split|small] [--rest-samples N]
    palpation explore --sim PHANTOM [--samples N] [--actions SPEC] [--workers W] [--save FILE.npz] ...
    palpation explore --foreign-like [--seed S] [--save FILE.npz] [--splits N] ...

The dataset format is documented in ``palpation_ros/exploration/dataset.py``. ``--json`` prints one
object with ``best_action``, ``best_accuracy`` (held-out accuracy of the top action by B^u),
``iterations_to_best`` ({"bayesian", "grid"}: palpation iterations after the shared initial pass, one per
action, until each search reaches its final held-out accuracy and keeps it) and ``actions`` (each action's ``benefit`` B^u,
``confidence`` ζ and held-out ``accuracy``; under the small-data protocol also ``cv_benefit``, ``cv_confidence``
and ``cv_balanced_accuracy``, by cross-validation within the training palpations), ``protocol``,
``best_held_out`` (the best action's held-out accuracy, its 95 % Wilson interval, balanced accuracy and
the majority baseline), plus the search curves and, for simulation, ``generation`` (timings, real-time
factor, aborted palpations), and with ``--splits N`` ``across_splits`` (both searches on N random splits:
per-split iterations, their medians and ratio; the best action's mean accuracy, the majority's, and the
share of splits it beats the majority in).
"""
from __future__ import annotations

import json
import sys

HELP = "Bayesian exploration of palpation actions (seed 002) on an NPZ dataset or simulated palpations"


def add_arguments(parser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--dataset", metavar="FILE", help="an NPZ dataset (X, action, label[, action_params])")
    src.add_argument("--sim", metavar="PHANTOM", help="generate the dataset by palpating this phantom in simulation")
    src.add_argument("--foreign-like", action="store_true",
                     help="generate a set built like a foreign lab's (17 actions x 16 palpations, 4 over a nodule, "
                          "7 taxels x 35 samples of raw counts; exploration/foreign_set.py) from the phantom and skin "
                          "model; the best action by construction is 'deep_press'")
    parser.add_argument("--classes", help="comma-separated classes to analyse (default: all in the data / "
                                          "every site label of the phantom)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures (search curves, benefit ranking, ...)")
    parser.add_argument("--seed", type=int, help="split / tie-break / simulation seed (default: params file)")
    parser.add_argument("--train-fraction", type=float, help="training share per (class, action) (default 0.6)")
    parser.add_argument("--iterations", type=int, help="palpation iterations of each search "
                                                       "(default: until the training palpations run out)")
    parser.add_argument("--splits", type=int, default=1,
                        help="also run both searches on this many random train / held-out splits (seeds seed, "
                             "seed+1, …) and report the medians (`across_splits`); default 1: the one split")
    parser.add_argument("--protocol", choices=("auto", "split", "small"),
                        help="split: rank actions by B^u of the 60/40 training fit; small: by B^u of that fit "
                             "with a variance prior, cross-validated figures beside it (exploration/small_data.py); "
                             "auto (default): small when an action has < 5 training palpations of a class")
    parser.add_argument("--rest-samples", type=int,
                        help="leading samples of each palpation taken at rest: each palpation's per-taxel median "
                             "over them is subtracted, for raw counts (default: the dataset's rest_samples, or 0)")
    parser.add_argument("--params-file", help="explorer params file (default config/exploration.yaml)")
    sim = parser.add_argument_group("simulation (--sim)")
    sim.add_argument("--samples", type=int, help="palpations per (class, action) (default 20)")
    sim.add_argument("--actions", default="all", help="on/off action ids: 'all' (64), '0,7,63' or '0-15'")
    sim.add_argument("--workers", type=int, help="processes palpating in parallel (default: params file, 0 = "
                                                  "min(2, CPU count))")
    sim.add_argument("--save", metavar="FILE", help="also save the generated dataset as NPZ (--sim, --foreign-like)")
    sim.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _print_summary(result: dict) -> None:
    gen = result.get("generation") or {}
    if "saved" in gen:
        print(f"saved the dataset to {gen['saved']}")
    if "palpations" in gen:
        print(f"simulated {gen['palpations']} palpations in {gen['wall_s']:.1f} s on {gen['workers']} process(es): "
              f"real-time factor {gen['realtime_factor']:.1f} overall, {gen['realtime_factor_per_process']:.1f} "
              f"per process; {gen['aborted']} aborted at the force limit (max force {gen['max_force_n']:.1f} N)")
    rest = f" (each palpation's baseline removed: the median of its first {result['rest_samples']} samples)" \
        if result["rest_samples"] else ""
    print(f"classes {', '.join(result['classes'])}: {result['palpations']} palpations, "
          f"{result['time_samples']} time samples x {result['taxels']} taxels{rest}")
    small = result["protocol"] == "small"
    print(f"protocol {result['protocol']}: " + (
        f"actions ranked by B^u of the training fit with a variance prior of {result['prior_strength']:g} "
        f"palpations, its centre moderated towards the actions' mean spread "
        f"(SD {result['shared_variance'] ** 0.5:.4g} on PC1) with {result['shared_prior_strength']:g} "
        f"degrees of freedom; "
        f"{result['cv']} within the training palpations beside it (B^u 'cvB', balanced accuracy "
        f"'cvacc')" if small else "actions ranked by B^u of the training fit"))
    ranked = sorted(result["actions"], key=lambda e: -e["benefit"])
    width = max(6, *(len(str(e["action"])) for e in ranked))
    print(f"  {'rank':>4} {'action':>{width}} {'B^u':>6} {'zeta':>6}" + (f" {'cvB':>6} {'cvacc':>6}" if small else "")
          + f" {'acc':>6}  params")
    for i, e in enumerate(ranked[:10]):
        cv = f" {e['cv_benefit']:6.3f} {e['cv_balanced_accuracy']:6.3f}" if small else ""
        print(f"  {i + 1:>4} {e['action']:>{width}} {e['benefit']:6.3f} {e['confidence']:6.3f}{cv} {e['accuracy']:6.3f}  "
              f"{e.get('description', '')}")
    held = result["best_held_out"]
    print(f"best action {result['best_action']} (top by B^u{' with the variance prior' if small else ''}): held-out accuracy {result['best_accuracy']:.3f} "
          f"({held['correct']}/{held['held_out']}, 95 % Wilson {held['wilson_95'][0]:.2f}-{held['wilson_95'][1]:.2f}; "
          f"balanced {held['balanced_accuracy']:.3f}) against {held['majority_accuracy']:.3f} for the majority "
          f"class '{held['majority_class']}'; highest {result['highest_accuracy']:.3f}, average "
          f"{result['average_accuracy']:.3f} over {len(result['actions'])} actions")
    it = result["iterations_to_best"]
    print(f"iterations after the initial pass to the final accuracy: Bayesian Exploration {it['bayesian']} "
          f"({result['search']['bayesian']['final_accuracy']:.3f}), grid search {it['grid']} "
          f"({result['search']['grid']['final_accuracy']:.3f})")
    splits = result.get("across_splits")
    if splits:
        ratio = "n/a" if splits["median_ratio"] is None else f"{splits['median_ratio']:.2f}"
        print(f"over {len(splits['runs'])} splits: median iterations Bayesian {splits['bayesian_median']:.0f}, "
              f"grid {splits['grid_median']:.0f} (ratio {ratio}); Bayesian sooner in "
              f"{100 * splits['bayesian_sooner_share']:.0f} % of the splits")
        print(f"  best action's held-out accuracy: mean {splits['best_accuracy_mean']:.3f} against "
              f"{splits['majority_accuracy_mean']:.3f} for the majority class, above it in "
              f"{100 * splits['beats_majority_share']:.0f} % of the splits; picked "
              + ", ".join(f"{a} ({n}x)" for a, n in splits["picked"].items()))
    if "accuracy_by_active_parameters" in result:
        print("average accuracy by active parameters: " + ", ".join(
            f"{k}: {v:.3f}" for k, v in result["accuracy_by_active_parameters"].items()))
        if "active_parameters_spearman" in result:
            rank = result["active_parameters_spearman"]
            print(f"  over every action: Spearman rho {rank['rho']:+.2f} (p = {rank['p']:.2g})")
    for pair in result.get("class_pairs", []):
        print(f"  {' vs '.join(pair['classes'])}: highest {pair['highest_accuracy']:.3f} "
              f"(average {pair['average_accuracy']:.3f})")
    for f in result.get("plots", []):
        print(f"wrote {f}")


def run(args) -> int:
    from palpation_ros.exploration.actions import ExplorerConfig, describe, on_off_actions, parse_action_ids
    from palpation_ros.exploration.analysis import across_splits, analyse
    from palpation_ros.exploration.dataset import load_dataset

    cfg = ExplorerConfig.load(args.params_file, seed=args.seed, samples=args.samples, workers=args.workers,
                              train_fraction=args.train_fraction)
    classes = [c.strip() for c in args.classes.split(",") if c.strip()] if args.classes else None
    if args.splits < 1:
        raise ValueError(f"--splits must be >= 1, got {args.splits}")
    generation = None
    if args.dataset:
        ds = load_dataset(args.dataset)
        if classes:
            ds = ds.select_classes(classes)
    elif args.foreign_like:
        from palpation_ros.exploration.foreign_set import foreign_like_dataset

        ds = foreign_like_dataset(cfg.seed)
        if args.save:
            generation = {"saved": str(ds.save(args.save))}
    else:
        from palpation_ros.exploration.rig import generate_dataset
        from palpation_ros.phantoms.phantom import Phantom

        phantom = Phantom.load(args.sim)
        if classes is None:
            classes = sorted({s.label for s in phantom.sites})
        if len(classes) < 2:
            raise ValueError("--classes: give at least two classes to discriminate")
        if cfg.samples < 2:
            raise ValueError("--samples: needs at least 2 palpations per (class, action) to hold some out")
        actions = on_off_actions(cfg)
        ds, generation = generate_dataset(args.sim, actions, classes, cfg.samples, cfg,
                                          action_ids=parse_action_ids(args.actions), workers=cfg.workers,
                                          seed=cfg.seed, progress=not args.no_progress)
        generation.update(phantom=phantom.name, samples=cfg.samples, timestep_s=cfg.timestep_s)
        if args.save:
            generation["saved"] = str(ds.save(args.save))
    protocol = args.protocol or cfg.protocol
    result = analyse(ds, cfg.train_fraction, cfg.seed, args.plots, args.iterations, protocol, cfg.small_data,
                     args.rest_samples)
    if args.splits > 1:  # the report's own split first, then seed + 1, seed + 2, …
        others = [analyse(ds, cfg.train_fraction, seed, None, args.iterations, protocol, cfg.small_data,
                          args.rest_samples)
                  for seed in range(cfg.seed + 1, cfg.seed + args.splits)]
        result["across_splits"] = across_splits([result] + others)
    if ds.action_params is not None:
        for e in result["actions"]:
            e["description"] = describe(ds.action_params[e["action"]])
    if generation:
        result["generation"] = generation
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        _print_summary(result)
    return 0
