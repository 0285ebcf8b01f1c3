"""``palpation evaluate``: test phase and free-running rollout of path models on held-out demonstrations."""
from __future__ import annotations

import json

HELP = "evaluate path models on held-out demonstrations (MAE, DTW, plots)"


def add_arguments(parser) -> None:
    parser.add_argument("--bags", required=True, help="directory of demonstration bags (or one bag)")
    parser.add_argument("--model", required=True, help="model file written by palpation train")
    parser.add_argument("--train-bags", help="directory of the model's training demonstrations, for the demo and "
                        "median references when --bags holds only unseen ones (default: those found in --bags)")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument("--plots", help="directory for PNG plots (per coordinate and the 3D path)")
    parser.add_argument("--phantom", help="phantom of bags that do not name one (default silicone_block)")


def run(args) -> int:
    import torch

    from palpation_ros.learning.dataset import DatasetConfig, load_demonstrations
    from palpation_ros.learning.evaluation import (demonstration_baseline, evaluate_model, plot, public,
                                                   single_path_floor, table, training_median_path)
    from palpation_ros.learning.path import load_model_file

    torch.set_num_threads(1)
    models, blob = load_model_file(args.model)
    dataset = DatasetConfig.from_params(blob["dataset"])
    demos = load_demonstrations(args.bags, dataset, args.phantom, progress=not args.json)
    # Held out: every bag the model was not trained on (the file's test set when given its bags).
    trained_on = set(blob["train_demos"])
    held_out = [d for d in demos if d.name not in trained_on]
    if not held_out:
        raise ValueError(f"{args.bags}: every demonstration there was used to train {args.model}; "
                         "give bags it has not seen")
    results = {name: evaluate_model(model, held_out) for name, model in models.items()}
    # References without a model, from the training demonstrations (in --bags, or --train-bags): a
    # recorded demonstration as the path, and their pointwise median.
    trained = [d for d in demos if d.name in trained_on]
    if args.train_bags:
        trained = [d for d in load_demonstrations(args.train_bags, dataset, args.phantom, progress=not args.json)
                   if d.name in trained_on]
        if not trained:
            raise ValueError(f"{args.train_bags}: none of {args.model}'s training demonstrations is there")
    baseline = demonstration_baseline(trained, held_out, dataset.window_in) if trained else None
    median = training_median_path(trained, held_out, dataset.window_in) if trained else None
    floor = single_path_floor(held_out, dataset.window_in)
    if args.plots:
        files = plot(results, held_out, args.plots)
    if args.json:
        print(json.dumps({"models": {name: public(r) for name, r in results.items()},
                          "demonstration_baseline": baseline,
                          "training_median_path": median, "single_path_floor": floor}))
        return 0
    print(f"{len(held_out)} held-out demonstrations: {', '.join(d.name for d in held_out)}")
    print(table(results, baseline, floor, median))
    if args.plots:
        print("plots: " + ", ".join(files))
    return 0
