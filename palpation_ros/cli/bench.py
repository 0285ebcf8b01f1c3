"""``palpation bench <target>``: measured speed, as a table or one JSON object.

Targets compare parts as shares of one run, because these machines are shared and noisy; the
figures are what this run measured, not targets.
"""
from __future__ import annotations

import json
import math
import sys

HELP = ("measure speed: 'sim' = the lockstep rig's real-time factor and per-part step times; "
        "'graph' = the teleop graph over DDS: latency, drops, real-time factor, per-node rate and CPU; "
        "'heart' = per-step cost of the heart-motion predictors, streaming against window recomputation; "
        "'explore' = the full seed-002 experiment (64 actions x classes x 20 palpations) simulated and analysed; "
        "'paths' = training time of the four path models on --bags and the rollout time of a whole path; "
        "'messages' = CPU of one 500 Hz message stream by the ways a node can publish and take it; "
        "'link' = the teleop graph split over two emulated sites at each --delays x --loss setting (needs root); "
        "'examine' = each --strategies examiner on each phantom of --phantoms in the lockstep rig, scored")
TARGETS = ("sim", "graph", "heart", "explore", "paths", "messages", "link", "examine")


def add_arguments(parser) -> None:
    parser.add_argument("target", choices=TARGETS, help="what to measure")
    parser.add_argument("--duration", type=float,
                        help="seconds to time: simulated (sim, default 40), of the running graph (graph, default 30) "
                             "or of each message-cost process (messages, default 8)")
    parser.add_argument("--phantom", help="phantom name (default: the params file's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-bag", action="store_true",
                        help="graph: run without the recorder (the teleop nodes alone)")
    parser.add_argument("--process-per-node", action="store_true",
                        help="graph: run it with a process per node, then with each site's nodes in one process "
                             "(launch's default), and compare; link: run each setting with a process per node")
    parser.add_argument("--view", action="store_true",
                        help="graph: run it twice, without and then with the viewer node (palpation launch --view, "
                             "no browser connected), and show both")
    parser.add_argument("--bags", help="paths: directory of demonstration bags to train on (palpation demos)")
    parser.add_argument("--delays", default="0,10,50,100", metavar="MS,...",
                        help="link: one-way delays to run (ms, default 0,10,50,100)")
    parser.add_argument("--loss", default="0,1", metavar="PCT,...", help="link: losses to run (%%, default 0,1)")
    parser.add_argument("--phantoms", metavar="DIR", help="examine: directory of phantom files (palpation phantoms "
                        "generate --out DIR)")
    parser.add_argument("--strategies", default="adaptive,learned,grid", help="examine: comma-separated strategies "
                        "(default adaptive,learned,grid)")
    parser.add_argument("--workers", type=int, default=2, help="examine: worker processes (default 2)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    result = _measure(args)
    if args.json:
        print(json.dumps(result))
    else:
        from palpation_ros.cli.bench_print import PRINTERS

        PRINTERS[args.target](result)
    return 0


def _measure(args) -> dict:
    # Progress bars go to stderr, with --json too: its stdout stays one object.
    if args.target == "examine":
        from palpation_ros.examiner.bench import bench_examine, parse_strategies

        if not args.phantoms:
            raise ValueError("bench examine needs --phantoms DIR (phantom files, e.g. from palpation phantoms generate)")
        return bench_examine(args.phantoms, parse_strategies(args.strategies), args.workers)
    if args.target == "paths":
        from palpation_ros.learning.bench import bench_paths

        if not args.bags:
            raise ValueError("bench paths needs --bags DIR (demonstration bags, e.g. from palpation demos)")
        return bench_paths(args.bags, progress=True)
    if args.target == "explore":
        from palpation_ros.exploration.bench import bench_explore

        return bench_explore(args.phantom or "training_phantom_2", seed=args.seed, progress=True)
    if args.target == "heart":
        from palpation_ros.heart.bench import bench_heart

        return bench_heart(seed=args.seed)
    if args.target == "graph":
        return _measure_graph(args)
    if args.target == "link":
        from palpation_ros.sites.bench import bench_link

        return bench_link(_numbers("--delays", args.delays), _numbers("--loss", args.loss), args.duration or 20.0,
                          progress=True, compose=not args.process_per_node)
    if args.target == "messages":
        from palpation_ros.ros.message_costs import bench_messages

        return bench_messages(args.duration or 8.0, progress=lambda name: print(f"measured {name}", file=sys.stderr))
    from palpation_ros.sim.bench import bench_sim

    return bench_sim(args.duration or 40.0, args.phantom, args.seed)


def _measure_graph(args) -> dict:
    """The graph bench once, or twice to compare: ``--view`` without and with the viewer;
    ``--process-per-node`` with a process per node, then with each site's nodes in one process."""
    from palpation_ros.graph.bench import bench_graph
    from palpation_ros.ros.bare_pair import bare_pair_latency
    from palpation_ros.ros.diagnostics_listener import DiagnosticsListener

    def once(**options) -> dict:
        return bench_graph(args.duration or 30.0, args.phantom, args.seed, DiagnosticsListener, bare_pair_latency,
                           record=not args.no_bag, **options)

    if args.view:
        runs = {}
        for view in (False, True):
            print(f"running the graph {'with' if view else 'without'} the viewer", file=sys.stderr, flush=True)
            runs["with_viewer" if view else "without_viewer"] = once(view=view)
        return runs
    if args.process_per_node:
        runs = {}
        for compose in (False, True):
            print(f"running the graph {'with each site in one process' if compose else 'with a process per node'}",
                  file=sys.stderr, flush=True)
            runs["composed" if compose else "per_node"] = once(compose=compose)
        runs["cpu_composed_over_per_node"] = (runs["composed"]["cpu_total_share"] / runs["per_node"]["cpu_total_share"])
        return runs
    return once()


def _numbers(flag: str, text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{flag} takes comma-separated numbers, not '{text}'") from None
    if not values or any(not (math.isfinite(v) and v >= 0) for v in values):
        raise ValueError(f"{flag} takes numbers >= 0, not '{text}'")
    return values
