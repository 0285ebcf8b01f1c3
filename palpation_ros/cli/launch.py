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
import os
import sys
import tempfile
import time
from pathlib import Path

from palpation_ros.config import node_params, read_params_file
from palpation_ros.graph.scenarios import HEART_MODELS, SCENARIOS, SITES

# After a node died the launcher must be gone within 2 s; rclpy's teardown alone is 0.15-0.3 s of that.
EXIT_WITHOUT_TEARDOWN = True

HELP = "start a node graph (teleop, replay, heart, explore) as processes, run it for a duration or until Ctrl-C, record it with --bag"

PROGRESS_EVERY_S = 5.0  # when stdout is not a terminal: one progress line this often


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


def site_link_spec(plan):
    """The node that watches this site's link to the other (started first, so the run's outages are all seen)."""
    from palpation_ros.graph.scenarios import NodeSpec

    return NodeSpec(f"{plan.site}_link", node="site_link", params={"site": plan.site, "peer": plan.peer},
                    publishes=(f"/link/{plan.site}/ping",), site=plan.site)


def _check_phantom(name: str | None) -> None:
    if name is None:
        return
    from palpation_ros.phantoms.phantom import Phantom

    Phantom.load(name)  # UnknownPhantomError (a ValueError) lists the available ones


def _params_file(path: str | None) -> tuple[Path, dict]:
    """The params file every node gets and its sections, read here first so that a malformed one is
    one error line naming it (each node would print rcl's parse error in a traceback)."""
    from palpation_ros.config import DEFAULT_PARAMS_FILE, config_dir

    params = Path(path) if path else config_dir() / DEFAULT_PARAMS_FILE
    sections = read_params_file(params)  # FileNotFoundError, or FileFormatError naming the file and the line
    return params.resolve(), sections


def _print_bag(bag: Path) -> None:
    from palpation_ros.bags import info
    from palpation_ros.bags.info_table import info_table

    try:
        summary = info(bag)
    except (FileNotFoundError, ValueError) as err:
        print(f"bag {bag}: cannot read it: {err}")
        return
    print()
    print(info_table(summary))


def _print_summary(launcher, bag: Path | None, bag_table: bool = True) -> None:
    """What each node reported, then the bag's topics (``bag_table``; reading the bag takes a few
    tenths of a second, which a run that lost a node skips: it exits within 2 s)."""
    from palpation_ros.graph.logs import tail, totals_line

    print("\nnodes:")
    for node in launcher.nodes:
        if node.popen is None:
            continue
        code = node.returncode
        print(f"  {node.name} (pid {node.pid}, exit code {code})")
        if node.spec.parts:  # a process of several nodes: each one's totals
            for name in node.spec.node_names:
                print(f"    {name}: {totals_line(node.log_path, name) or '(no totals line in its log)'}")
        elif (line := totals_line(node.log_path)) is not None:
            print(f"    {line}")
        elif node.name == "recorder":
            closed = [l for l in tail(node.log_path, 200) if "bag closed" in l]
            print(f"    {closed[-1].split(']: ', 1)[-1] if closed else 'no bag closed line in its log'}")
        else:
            print("    (no totals line in its log)")
        results = [l for l in tail(node.log_path, 50) if "]: result: " in l]  # what a node measured
        if results:
            print(f"    {results[-1].split(']: ', 1)[-1]}")
    if bag is not None and bag.exists():
        if bag_table:
            _print_bag(bag)
        else:
            print(f"\nbag: {bag} (its topics: palpation bag info {bag})")


class _Progress:
    def __init__(self, duration: float | None):
        self.duration = duration
        self.tty = sys.stdout.isatty()
        self.last = -1e9

    def update(self, elapsed: float, force: bool = False) -> None:
        total = f" / {self.duration:.1f} s" if self.duration else " s (Ctrl-C to stop)"
        text = f"running: {elapsed:6.1f}{total}"
        if self.tty:
            if force or elapsed - self.last >= 0.1:
                print(f"\r{text}", end="", flush=True)
                self.last = elapsed
        elif force or elapsed - self.last >= PROGRESS_EVERY_S:
            print(text, flush=True)
            self.last = elapsed

    def end(self) -> None:
        if self.tty:
            print(flush=True)


class _TerminalHandover:
    """While an operator's node has this terminal, the launcher's own messages go to
    ``<log_dir>/launch.log`` (its screen is not written over); ``restore`` gives the terminal back,
    with the settings it had (a node killed outright cannot restore them itself).

    The operator's node answers the leader's states (its hand closes the haptic loop) but must stay
    in the terminal's session for the keys, so that session gets the node's ``loop_nice`` while it
    runs (``set_autogroup_nice``), as every other node has its own; with the session at 0 the hand's
    wrenches came late under load and the leader flew off."""

    def __init__(self, log_dir: Path, operators: list[str], nice: int):
        from palpation_ros.autogroup import autogroup_nice, set_autogroup_nice
        from palpation_ros.teleoperators.terminal import save_terminal

        self.nice = autogroup_nice()
        if self.nice is not None and nice < self.nice:
            try:
                set_autogroup_nice(nice)
            except OSError as err:
                print(f"the operator's session keeps nice {self.nice} ({err}): its hand may lag on a busy machine")
        self.saved = save_terminal()
        self.log = open(log_dir / "launch.log", "a")
        print(f"{', '.join(operators)} has this terminal until the graph stops (q or Ctrl-C); the launcher's "
              f"messages: {self.log.name}", flush=True)
        self.stdout, sys.stdout = sys.stdout, self.log

    def restore(self) -> None:
        from palpation_ros.autogroup import set_autogroup_nice
        from palpation_ros.teleoperators.terminal import restore_terminal

        sys.stdout = self.stdout
        self.log.close()
        restore_terminal(self.saved)
        if self.nice is not None:
            try:
                set_autogroup_nice(self.nice)
            except OSError:
                pass  # the session keeps the operator's value; nothing the user can act on


def run(args) -> int:
    from palpation_ros.graph import Launcher, NodeDied, StartTimeout, get_scenario, graph_env, recorder_spec
    from palpation_ros.graph.running import StopSignals, run_until

    scenario = get_scenario(args.scenario)
    if args.duration is not None and args.duration <= 0:
        raise ValueError(f"--duration must be > 0 (got {args.duration})")
    params_file, sections = _params_file(args.params_file)
    _check_phantom(args.phantom or node_params(sections, "/**").get("phantom"))
    if args.network and (args.site or args.peer):
        raise ValueError("--network does not go with --site and --peer: a site discovers this machine and its "
                         "peer only")
    env = graph_env(args.domain_id, args.network)
    options = {option: getattr(args, option) for option in args.scenario_options}
    if options.get("train_samples") is not None and options["train_samples"] < 10:
        raise ValueError(f"--train-samples must be >= 10 (got {options['train_samples']})")
    specs = scenario.configure(phantom=args.phantom, **options)
    if args.view:  # last: it only listens, and the graph's start does not wait for it
        if args.emulated_sites or args.site:
            raise ValueError("--view runs the viewer beside a graph on this host: not with --site or --emulated-sites")
        from palpation_ros.graph.scenarios import viewer_spec

        specs.append(viewer_spec(args.view_port, args.view_bind, phantom=args.phantom))
    if not args.process_per_node:
        from palpation_ros.graph.scenarios import compose_by_site

        specs = compose_by_site(specs)
    if args.emulated_sites:
        operators = [spec.name for spec in specs if spec.terminal]
        if operators:  # the console site's launch gets this terminal: check it before the network is made
            from palpation_ros.teleoperators.terminal import require_terminal

            require_terminal(f"palpation launch {scenario.name} --emulated-sites with {', '.join(operators)}")
        if args.site or args.peer:
            raise ValueError("--emulated-sites runs both sites; it takes no --site or --peer")
        from palpation_ros.cli.launch_sites import run_emulated

        return run_emulated(args, SCENARIO_FLAGS[scenario.name], operator=bool(operators))
    if (args.console_bag or args.robot_clock_offset is not None
            or any(getattr(args, f"link_{name}") is not None for name in ("delay", "jitter", "loss", "rate"))):
        raise ValueError("--console-bag, --robot-clock-offset and the --link-* flags are for the emulated sites: "
                         "they need --emulated-sites")
    plan = None
    if args.site or args.peer:
        from palpation_ros.graph.sites import PeerTopics, site_env, split

        if not (args.site and args.peer):
            raise ValueError("--site and --peer go together: this site's name and the other site's address")
        plan = split(specs, args.site, args.peer)
        env = site_env(env, plan.peer)
        specs = [site_link_spec(plan), *plan.nodes]
    operators = [spec.name for spec in specs if spec.terminal]  # nodes that take this terminal (at this site)
    if operators:
        from palpation_ros.teleoperators.terminal import require_terminal

        require_terminal(f"palpation launch {scenario.name} with {', '.join(operators)}")  # before any node starts

    topic_types = scenario.topic_types
    if plan is not None:  # both sites' link topics too
        from palpation_ros.topics import TOPICS

        topic_types.update({topic: TOPICS[topic] for topic in TOPICS if topic.startswith("/link/")})
    bag = Path(args.bag).resolve() if args.bag else None
    recorder = None
    if bag is not None:
        if bag.exists():
            raise ValueError(f"--bag {bag} already exists (the recorder writes a new bag directory)")
        bag.parent.mkdir(parents=True, exist_ok=True)
        recorder = recorder_spec(str(bag), sorted(topic_types) + ["/diagnostics"])
        from palpation_ros.graph.recording import space_warning

        if (warning := space_warning(bag, scenario.name, args.duration)) is not None:
            print(f"palpation launch: warning: {warning}", file=sys.stderr, flush=True)
    if args.log_dir:
        log_dir = Path(args.log_dir).resolve()
    elif bag is not None:
        log_dir = bag.with_name(bag.name + ".logs")
    else:
        log_dir = Path(tempfile.mkdtemp(prefix=f"palpation-{scenario.name}-"))
    where = "" if plan is None else f"the {plan.site} site, peer {plan.peer} ({plan.other}); "
    reach = ("the network" if args.network else "this machine only" if plan is None
             else f"this machine and {plan.peer}")
    print(f"palpation launch {scenario.name}: {where}ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, discovery on {reach}, "
          f"Fast DDS profile {Path(env.get('FASTRTPS_DEFAULT_PROFILES_FILE', 'none')).name}, params {params_file}",
          flush=True)
    print(f"logs: {log_dir}", flush=True)
    if bag is not None:
        print(f"bag:  {bag}", flush=True)
    if args.view:  # the URL once the viewer serves it: a browser opened on it at once must find the page
        from palpation_ros.view.server import announce_when_serving

        announce_when_serving(args.view_bind, args.view_port, args.start_timeout)

    # The probe (and so this process) joins the graph's domain with the graph's discovery and its Fast
    # DDS profile: without the profile its participants would listen on every interface.
    for name in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY",
                 "FASTRTPS_DEFAULT_PROFILES_FILE"):
        if name in env:
            os.environ[name] = env[name]
        else:
            os.environ.pop(name, None)

    from palpation_ros.ros.graph_probe import GraphMismatch, GraphProbe
    from palpation_ros.ros.run_watcher import RecordingStopped, RunWatcher, TriggerFailed

    with StopSignals() as stop:
        launcher = Launcher(specs, log_dir, params_file=params_file, env=env, recorder=recorder,
                            stop_timeout_s=args.stop_timeout)
        handover = None
        if operators:
            nice = min(int(node_params(sections, name).get("loop_nice", 0)) for name in operators)
            handover = _TerminalHandover(log_dir, operators, nice)
        status, died = 0, False
        error = None  # said again once an operator's screen gives the terminal back: it draws over the first
        progress = _Progress(args.duration)
        watcher = None
        try:
            if scenario.trigger or scenario.until or bag is not None:  # a recording is watched from its start
                watcher = RunWatcher(scenario, bag)
            probe = GraphProbe(topic_types, recording=bag is not None)
            try:
                started_at = time.monotonic()
                should_stop = lambda: stop.signal is not None or (  # noqa: E731
                    watcher is not None and watcher.stopped_recording())
                before = None if plan is None else (
                    lambda spec: probe.peer_missing(plan.before.get(spec.name, PeerTopics()), plan.other, plan.peer))
                complete = launcher.start(probe.missing, timeout_s=args.start_timeout, should_stop=should_stop,
                                          before=before)
                if complete and plan is not None:  # this site runs: now every topic of the other one
                    complete = launcher.wait(lambda: probe.peer_missing(plan.peer_topics, plan.other, plan.peer),
                                             started_at + args.start_timeout, args.start_timeout, should_stop,
                                             f"from the {plan.other} site at {plan.peer}")
            finally:
                probe.close()
            if watcher is not None and watcher.recording_stopped:
                raise RecordingStopped(f"{watcher.recording_stopped} (while the graph started); stopping: the bag "
                                       "keeps what was written before")
            if complete:
                print(f"all {len(scenario.expected_topics)} topics have a publisher "
                      f"({time.monotonic() - started_at:.1f} s to start); running", flush=True)
                begin = time.monotonic()
                if watcher is not None:
                    watcher.call_trigger(should_stop=lambda: stop.signal is not None or launcher.poll() is not None)

                def check(elapsed_s: float) -> str | None:
                    """Why the run ends now: a node died or the recording stopped (raised), the scenario finished."""
                    if (dead := launcher.poll()) is not None:
                        raise NodeDied(dead)
                    if watcher is not None and watcher.finished:
                        print(f"\n{watcher.finished}: stopping", flush=True)
                        return watcher.finished
                    if watcher is not None and watcher.stopped_recording():
                        progress.end()
                        raise RecordingStopped(f"{watcher.recording_stopped} ({elapsed_s:.1f} s into the run); "
                                               "stopping the run: the bag keeps what was written before")
                    progress.update(elapsed_s)
                    return None

                run_until(stop, args.duration, launcher.poll_s, check, began=lambda: begin,
                          wait=time.sleep if watcher is None else watcher.spin)
                progress.update(time.monotonic() - begin, force=True)
                progress.end()
            if stop.signal is not None:
                print(f"{stop.name}: stopping", flush=True)
        except NodeDied as err:
            progress.end()
            print(f"palpation launch: error: {err}", file=sys.stderr, flush=True)
            status, error = 1, str(err)
            died = True
        except (StartTimeout, GraphMismatch, TriggerFailed, RecordingStopped) as err:
            print(f"palpation launch: error: {err}", file=sys.stderr, flush=True)
            status, error = 1, str(err)
        finally:
            if watcher is not None:
                watcher.close()
            t0 = time.monotonic()
            launcher.stop(at_once=died)
            if handover is not None:
                handover.restore()
                if error is not None:
                    print(f"palpation launch: error: {error}", file=sys.stderr, flush=True)
            print(f"stopped every node in {time.monotonic() - t0:.1f} s", flush=True)
    unclean = launcher.unclean()
    if unclean and status == 0:
        print("palpation launch: error: not every node stopped cleanly: " + "; ".join(unclean),
              file=sys.stderr, flush=True)
        status = 1
    _print_summary(launcher, bag, bag_table=not died)
    print(f"logs: {log_dir}", flush=True)
    return status
