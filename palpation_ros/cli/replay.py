"""``palpation replay``: a learned path replayed by the follower in the lockstep rig, then examined.

The ``palpation launch replay`` graph's work in one process (``palpation_ros/sim/replay.py``):
roll the model out from ``--demo``'s first window, carry the path onto ``--phantom``
surface-relatively, replay it with surface following, and print ``palpation examine``'s figures
with the run's (state, forces). Deterministic, and faster than real time.
"""
from __future__ import annotations

import json

HELP = "replay a learned path on any phantom in the in-process lockstep rig and examine it"


def add_arguments(parser) -> None:
    parser.add_argument("--model", required=True, help="the path model file (palpation train --out)")
    parser.add_argument("--demo", required=True, help="the demonstration bag whose first window starts the path")
    parser.add_argument("--phantom", default="silicone_block", help="phantom to palpate (default silicone_block)")
    parser.add_argument("--points", type=int, help="poses of the path (default: the model file's)")
    parser.add_argument("--seed", type=int, default=0, help="tactile-noise seed")
    parser.add_argument("--plots", metavar="DIR", help="write the examination's PNGs here")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(args) -> int:
    import numpy as np

    from palpation_ros.examination.config import ExaminationConfig
    from palpation_ros.examination.report import examine_record
    from palpation_ros.learning.dataset import DatasetConfig, read_demonstration
    from palpation_ros.learning.path import load_model_file, model_phantom
    from palpation_ros.learning.surface import carry_path
    from palpation_ros.phantoms.phantom import Phantom
    from palpation_ros.sim.replay import ReplayRig

    models, blob = load_model_file(args.model)
    model = next(iter(models.values()))
    demo = read_demonstration(args.demo, DatasetConfig.from_params(blob["dataset"]))
    learned_on, target = Phantom.load(model_phantom(blob)), Phantom.load(args.phantom)
    rig = ReplayRig(target, seed=args.seed, overrides={"replay_follow_surface": True})
    try:
        window = carry_path(demo.xyz_m[:model.window], Phantom.load(demo.phantom), learned_on, rig.pad.size_m)
        path = carry_path(model.rollout(window, args.points or int(blob["path_points"])), learned_on, target,
                          rig.pad.size_m)
        result = rig.run(path, model.period_s, progress=not args.json)
        examination = examine_record(result.record, target, rig.pad, ExaminationConfig.load())
    finally:
        rig.close()
    pressing = result.force_n[result.pressing & (result.force_n > 0.5)]
    summary = {**examination.summary(), "replay_state": result.state, "replay_reason": result.reason,
               "max_force_n": result.max_force_n,
               "pressing_force_n": {"median": float(np.median(pressing)) if pressing.size else None,
                                    "p10": float(np.percentile(pressing, 10)) if pressing.size else None,
                                    "p90": float(np.percentile(pressing, 90)) if pressing.size else None},
               "plots": []}
    if args.plots:
        from palpation_ros.examination.plots import write_plots
        summary["plots"] = write_plots(examination, args.plots)
    if args.json:
        print(json.dumps(summary))
        return 0
    from palpation_ros.cli.examine import _print_summary

    print(f"replay on {target.name}: {result.state}{': ' + result.reason if result.reason else ''}, "
          f"max force {result.max_force_n:.2f} N, pressing at {summary['pressing_force_n']['median'] or 0:.2f} N (median)")
    _print_summary(summary)
    return 0
