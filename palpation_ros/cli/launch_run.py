"""``palpation launch``'s run: every flag checked and the graph to start built, before anything
starts (a wrong flag is one error line, not a half-started graph), then the session (``launch_session.py``)."""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from palpation_ros.cli.launch_session import LaunchedGraph, run_session
from palpation_ros.config import node_params, read_params_file
from palpation_ros.topics import TOPICS


def run_launch(args, scenario_flags) -> int:
    """``palpation launch`` with its parsed ``args`` (``scenario_flags``: the scenario's own, which the
    emulated sites pass on to each site's launch): check them all, then run the session."""
    from palpation_ros.graph import get_scenario, graph_env, recorder_spec

    scenario = get_scenario(args.scenario)
    if args.duration is not None and args.duration <= 0:
        raise ValueError(f"--duration must be > 0 (got {args.duration})")
    params_file, sections = _params_file(args.params_file)
    _check_phantom(args.phantom or node_params(sections, "/**").get("phantom"))
    if args.phantom:  # every node, the map and the viewer included, gets a phantom file by its absolute path
        from palpation_ros.phantoms.phantom import is_definition_file

        if is_definition_file(args.phantom):  # checked above: it exists; each node runs in a directory of its own
            args.phantom = str(Path(args.phantom).resolve())
    if args.network and (args.site or args.peer):
        raise ValueError("--network does not go with --site and --peer: a site discovers this machine and its "
                         "peer only")
    env = graph_env(args.domain_id, args.network)
    options = {option: getattr(args, option) for option in args.scenario_options}
    if options.get("train_samples") is not None and options["train_samples"] < 10:
        raise ValueError(f"--train-samples must be >= 10 (got {options['train_samples']})")
    specs = scenario.configure(phantom=args.phantom, **options)
    if args.map:
        from palpation_ros.graph.scenarios import with_map

        specs = with_map(specs, args.phantom)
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

        return run_emulated(args, scenario_flags, operator=bool(operators))
    if (args.console_bag or args.robot_clock_offset is not None
            or any(getattr(args, f"link_{name}") is not None for name in ("delay", "jitter", "loss", "rate"))):
        raise ValueError("--console-bag, --robot-clock-offset and the --link-* flags are for the emulated sites: "
                         "they need --emulated-sites")
    plan = None
    if args.site or args.peer:
        from palpation_ros.graph.sites import site_env, split

        if not (args.site and args.peer):
            raise ValueError("--site and --peer go together: this site's name and the other site's address")
        plan = split(specs, args.site, args.peer)
        env = site_env(env, plan.peer)
        specs = [site_link_spec(plan), *plan.nodes]
    operators = [spec.name for spec in specs if spec.terminal]  # nodes that take this terminal (at this site)
    if operators:
        from palpation_ros.teleoperators.terminal import require_terminal

        require_terminal(f"palpation launch {scenario.name} with {', '.join(operators)}")  # before any node starts
    operator_nice = min((int(node_params(sections, name).get("loop_nice", 0)) for name in operators), default=0)

    topic_types = {**scenario.topic_types, **{topic: TOPICS[topic] for spec in specs for topic in spec.publishes}}
    if plan is not None:  # both sites' link topics too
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
    graph = LaunchedGraph(scenario, specs, env, params_file, topic_types, log_dir, plan=plan, bag=bag,
                          recorder=recorder, operators=operators, operator_nice=operator_nice)
    return run_session(graph, args.duration, args.start_timeout, args.stop_timeout)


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
