"""``palpation launch <scenario>``: start a scenario's node graph, run it, stop it, summarise.

    palpation launch teleop [--seed N]
    palpation launch heart [--data SOURCE] [--model {ar,var,lstm,tcn,hold,none}] [--loop] [--train-samples N]
                           [--score-after S] [--score-for S]
    palpation launch replay --model models/path_tcn.pt --demo DEMO_BAG [--points N] [--seed N]
    palpation launch explore [--actions 0,4] [--samples 3] [--classes 5mm,none] [--result out.json] [--save out.npz]
                             [--seed N]

Each scenario is a sub-command taking its own flags (``SCENARIO_FLAGS``) and the common ones:
``--duration S --bag PATH --phantom NAME --params-file FILE --domain-id N --network --log-dir DIR
--start-timeout S --stop-timeout S``; any other flag is an error.

Each node is its own process (``palpation_ros.graph.Launcher``) with its log in the log directory
(``<bag>.logs/`` next to the bag, else a new temporary directory; printed at start). With ``--bag``
the recorder starts first, and each node is started only once the previous one's topics have a
publisher and the recorder has subscribed to them, so the bag holds a stream from (nearly) its first
message. The run starts once every topic of the scenario has a publisher, lasts ``--duration`` seconds
(default: until Ctrl-C), then the producers are stopped with SIGINT, the recorder last. If a node dies
the launcher names it, shows its last log lines, stops the rest and exits with status 1.

The summary lists each node's ``totals:`` line (messages published and received) and, with
``--bag``, the bag's topics, counts and rates (``palpation bag info``).
"""
from __future__ import annotations

import argparse

from palpation_ros.graph.scenarios import HEART_MODELS, SCENARIOS, SITES

# After a node died the launcher should be gone at once (0.3-0.5 s); rclpy's teardown alone would add 0.15-0.3 s.
EXIT_WITHOUT_TEARDOWN = True

HELP = "start a node graph (teleop, replay, heart, explore) as processes, run it for a duration or until Ctrl-C, record it with --bag"


def _common_flags() -> argparse.ArgumentParser:
    """The flags every scenario takes: how long, where to record and log, which graph, the phantom."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--duration", type=float, metavar="S",
                        help="seconds to run once started (default: until Ctrl-C)")
    common.add_argument("--bag", metavar="PATH",
                        help="record the scenario's topics and /diagnostics to this bag directory (must not exist)")
    common.add_argument("--phantom", metavar="NAME",
                        help="phantom name in config/phantoms/ (default: the params file's)")
    common.add_argument("--params-file", metavar="FILE",
                        help="ROS 2 params file for every node (default: config/teleop.yaml)")
    common.add_argument("--domain-id", type=int, metavar="N",
                        help="ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID or 0)")
    common.add_argument("--network", action="store_true",
                        help="discover peers on the network (default: this machine only, "
                             "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)")
    common.add_argument("--log-dir", metavar="DIR",
                        help="where the node logs go (default: <bag>.logs/ or a temporary directory)")
    common.add_argument("--start-timeout", type=float, default=90.0, metavar="S",
                        help="seconds allowed for every node to start and publish (default 90)")
    common.add_argument("--stop-timeout", type=float, default=5.0, metavar="S",
                        help="seconds a node gets to stop after SIGINT before SIGTERM, then SIGKILL (default 5)")
    common.add_argument("--process-per-node", action="store_true",
                        help="run every node in a process of its own (default: each site's physics and answering "
                             "nodes in one process, the recorder and the viewer apart: about half the CPU, but a "
                             "crash of one ends its site's process; docs/performance.md)")
    common.add_argument("--map", action="store_true",
                        help="also start the live stiffness map (nodes/stiffness_map.py; always on in examine and "
                             "with the keyboard operator)")
    common.add_argument("--view", action="store_true",
                        help="also start the viewer node (palpation view) and print the URL to open in a browser")
    common.add_argument("--view-port", type=int, default=9090, metavar="N",
                        help="with --view: the page's port; Rerun's gRPC server takes N + 1 (default 9090)")
    common.add_argument("--view-bind", default="127.0.0.1", metavar="ADDR",
                        help="with --view: the address the viewer listens on (default 127.0.0.1)")
    sites = common.add_argument_group("two sites (docs/sites.md)")
    sites.add_argument("--site", choices=SITES,
                       help="run only this site's nodes; the other site runs on the host at --peer")
    sites.add_argument("--peer", metavar="ADDR", help="the other site's IP address (discovery reaches only it)")
    sites.add_argument("--emulated-sites", action="store_true",
                       help="run both sites on this machine, each in its own network namespace, joined by the "
                            "emulated link (the --link-* flags); --bag is recorded at the robot site")
    sites.add_argument("--console-bag", metavar="PATH",
                       help="with --emulated-sites: record a second bag at the console site (one per site)")
    for name, unit, what in (("delay", "MS", "one-way delay (ms)"), ("jitter", "MS", "delay jitter (ms)"),
                             ("loss", "PCT", "packet loss each way (%%)"), ("rate", "MBIT", "rate limit (Mbit/s)")):
        sites.add_argument(f"--link-{name}", type=float, metavar=unit,
                           help=f"with --emulated-sites: the link's {what}, changeable later with palpation sites set")
    sites.add_argument("--robot-clock-offset", type=float, metavar="MS",
                       help="with --emulated-sites: the robot site's wall clock reads MS ahead of the console's "
                            "(behind if negative), as two computers' clocks do without chrony (libfaketime)")
    return common


def _flag(*names: str, **kwargs) -> tuple[tuple[str, ...], dict]:
    """One ``add_argument`` call, as data."""
    return names, kwargs


# Each scenario's own flags (its parser has these and the common ones); a flag's dest is the
# option of ``Scenario.configure`` it sets.
SCENARIO_FLAGS = {
    "teleop": (
        _flag("--seed", type=int, metavar="N", help="demonstrator and tactile-noise seed"),
        _flag("--operator", choices=("scripted", "keyboard"),
              help="who moves the leader: the scripted demonstrator (default) or a person at this terminal "
                   "(keys and a live screen of what the hand would feel; needs a TTY)"),
    ),
    "heart": (
        _flag("--data", metavar="SOURCE", help="heart-motion data: a CSV, an MCAP bag, 'synthetic' or "
                                               "'realistic[:SEED]' (default: config/heart.yaml's)"),
        _flag("--model", choices=HEART_MODELS,
              help="the predictor's model ('hold' = relay the newest POI without predicting; 'none' = no "
                   "predictor, the follower tracks the measured POI; default: heart.yaml's)"),
        _flag("--loop", action="store_true", default=None,
              help="start the data again when it ends (a 30 s file outlasts a TCN's training this way)"),
        _flag("--train-samples", type=int, metavar="N",
              help="samples the predictor collects before training (default 600)"),
        _flag("--score-after", type=float, metavar="S", dest="score_after_s",
              help="score the follower's tracking from S s after the first POI (default 0; 25 = the phantom "
                   "data's test part, after 600 training samples and 1 s to settle)"),
        _flag("--score-for", type=float, metavar="S", dest="score_for_s", help="… for S s (default: to the end)"),
    ),
    "explore": (
        _flag("--actions", help="the explorer's on/off action ids: 'all', '0,7,63' or '0-15' (default all)"),
        _flag("--samples", type=int, metavar="N",
              help="palpations per (class, action) (default: exploration.yaml's)"),
        _flag("--classes", help="comma-separated classes to palpate (default: every site label)"),
        _flag("--result", metavar="FILE", help="the explorer writes its result as JSON here"),
        _flag("--save", metavar="FILE", help="the explorer saves the palpations as an NPZ dataset here"),
        _flag("--seed", type=int, metavar="N", help="explorer (placement jitter, split) and tactile-noise seed"),
    ),
    "replay": (
        _flag("--model", metavar="FILE", help="the path model file (palpation train --out)"),
        _flag("--demo", metavar="BAG", help="the demonstration bag whose first window (50 contact samples) starts "
                                            "the rolled-out path"),
        _flag("--points", type=int, metavar="N", help="poses of the rolled-out path (default: the model file's, "
                                                       "the training demonstrations' mean length)"),
        _flag("--seed", type=int, metavar="N", help="tactile-noise seed"),
    ),
    "examine": (
        _flag("--strategy", choices=("adaptive", "learned", "grid"),
              help="adaptive: presses where the map is unsure (default); learned: seed 000's path; grid: presses "
                   "a pad's footprint apart"),
        _flag("--report", metavar="FILE", help="the examiner writes its report as JSON here"),
        _flag("--seed", type=int, metavar="N", help="tactile-noise seed"),
    ),
}


class _ScenarioParser(argparse.ArgumentParser):
    """A scenario's parser: a flag it does not take is its own error, shown with its own usage."""

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace, []


def add_arguments(parser: argparse.ArgumentParser) -> None:
    common = _common_flags()
    scenarios = parser.add_subparsers(dest="scenario", metavar="SCENARIO", required=True,
                                      parser_class=_ScenarioParser)
    for name, scenario in SCENARIOS.items():
        sub = scenarios.add_parser(name, parents=[common], help=scenario.description,
                                   description=f"{name}: {scenario.description}")
        group = sub.add_argument_group(f"{name} options")
        options = [group.add_argument(*names, **kwargs).dest for names, kwargs in SCENARIO_FLAGS[name]]
        sub.set_defaults(scenario_options=options)


def run(args) -> int:
    from palpation_ros.cli.launch_run import run_launch

    return run_launch(args, SCENARIO_FLAGS[args.scenario])
