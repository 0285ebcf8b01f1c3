"""``palpation bench <target>``: measured speed, as a table or one JSON object.

Targets compare parts as shares of one run, because these machines are shared and noisy; the
figures are what this run measured, not targets.
"""
from __future__ import annotations

import json
import math
import os
import re
import sys
import time

HELP = ("measure speed: 'sim' = the lockstep rig's real-time factor and per-part step times; "
        "'graph' = the teleop graph over DDS: latency, drops, real-time factor, per-node rate and CPU; "
        "'heart' = per-step cost of the heart-motion predictors, streaming against window recomputation; "
        "'explore' = the full seed-002 experiment (64 actions x classes x 20 palpations) simulated and analysed; "
        "'paths' = training time of the four path models on --bags and the rollout time of a whole path; "
        "'messages' = CPU of one 500 Hz message stream by the ways a node can publish and take it; "
        "'link' = the teleop graph split over two emulated sites at each --delays x --loss setting (needs root); "
        "'examine' = each --strategies examiner on each phantom of --phantoms in the lockstep rig, scored")
TARGETS = ("sim", "graph", "heart", "explore", "paths", "messages", "link", "examine")
LOOP_NODES = ("leader_arm", "follower_arm", "tactile_sensor")  # the nodes with a physics/sensor loop
WARM_UP_S = 4.0  # ignore the first seconds of a run: discovery, first contacts, JIT loading
STALL_PROBE_S = 5.0  # graph: the busy loop that measures the machine's own stalls before the graph starts
BARE_PAIR_S = 10.0  # graph: then two bare rclpy processes, the floor of the leader -> follower latency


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


def bench_sim(duration_s: float, phantom: str | None, seed: int) -> dict:
    """Time the full rig (demonstrator, wall, leader, follower with contact, tactile) at 1 kHz."""
    from palpation_ros.sim.rig import TeleopRig

    if duration_s <= 0:
        raise ValueError("--duration must be > 0 s")
    # One core, as the target is stated: the rig is single-threaded and must not borrow a second one.
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    rig = TeleopRig(phantom=phantom, seed=seed, program="palpation")
    try:
        start = time.perf_counter()
        recording = rig.run(duration_s)
        wall_s = time.perf_counter() - start
    finally:
        rig.close()
    steps = rig.tick
    arrays = recording.arrays()
    return {
        "realtime_factor": duration_s / wall_s,
        "simulated_s": duration_s,
        "wall_s": wall_s,
        "steps": steps,
        "step_us": wall_s / steps * 1e6,
        "part_step_us": {part: seconds / steps * 1e6 for part, seconds in rig.part_seconds.items()},
        "contact_share": float((arrays["indentation_m"] > 0).mean()),
        "phantom": rig.phantom.name,
        "cpu": core,
    }


def _interpolate(series: list[tuple[float, float]], t: float) -> float:
    """Value of a cumulative counter at time t from its (time, value) samples (linear)."""
    import numpy as np

    times, values = zip(*series)
    return float(np.interp(t, times, values))


def bench_graph(duration_s: float, phantom: str | None, seed: int, record: bool = True, view: bool = False,
                compose: bool = True) -> dict:
    """Run ``palpation launch teleop`` (with a bag unless ``record`` is False; with the viewer node when
    ``view``; each site's nodes in one process when ``compose``), listen to /diagnostics, time the
    processes' CPU.

    Latency is the follower's receive time minus the leader's header stamp for /leader/joint_states
    (percentiles over the steady window, from the follower's cumulative histograms in /diagnostics); drops compare, over the steady part of
    the run, what the leader published with what the follower received (both cumulative counters of
    /diagnostics, read at the same instants by interpolation); the real-time factor is the lowest of
    the physics loops' (simulated over wall seconds). Before the graph starts, the machine's own floor:
    its stalls (``host_stalls``) and the same stream between two bare rclpy processes.
    """
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    import numpy as np
    import psutil

    from palpation_ros.graph.latency import LATENCY_BIN_S, histogram_percentile_ms, measure_stalls, parse_histogram
    from palpation_ros.graph.launcher import graph_env
    from palpation_ros.graph.logs import find_totals_line
    from palpation_ros.ros.bare_pair import bare_pair_latency
    from palpation_ros.ros.diagnostics_listener import DiagnosticsListener

    if duration_s <= 0:
        raise ValueError("--duration must be > 0 s")
    domain = str(120 + os.getpid() % 100)
    # This process's participants (the listener, the bare pair) as the graph's: its domain and its Fast
    # DDS profile, loopback only.
    env = graph_env(int(domain))
    os.environ.clear()
    os.environ.update(env)
    work = Path(tempfile.mkdtemp(prefix="palpation-bench-graph-"))
    command = [sys.executable, "-m", "palpation_ros.cli.main", "launch", "teleop", "--duration", str(duration_s),
               "--log-dir", str(work / "logs"), "--domain-id", domain, "--seed", str(seed)]
    if record:
        command += ["--bag", str(work / "bag")]
    if phantom:
        command += ["--phantom", phantom]
    if view:
        command += ["--view", "--view-port", str(_free_port_pair())]
    if not compose:
        command.append("--process-per-node")
    stalls = measure_stalls(STALL_PROBE_S)
    bare_pair = bare_pair_latency(BARE_PAIR_S)
    listener = DiagnosticsListener("bench_graph")
    samples = listener.samples
    launch = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    cpu_start = cpu_end = None  # (wall time, {node: CPU seconds})
    running_since = None
    output = []
    try:
        import threading

        reader = threading.Thread(target=lambda: output.extend(launch.stdout), daemon=True)
        reader.start()
        while launch.poll() is None:
            listener.spin(0.1)
            if running_since is None and any("running" in line for line in output):
                running_since = time.time()
            if running_since is None:
                continue
            elapsed = time.time() - running_since
            if cpu_start is None and elapsed > WARM_UP_S:
                cpu_start = (time.time(), _node_cpu(launch.pid, psutil))
            if cpu_end is None and elapsed > duration_s - 1.0:
                cpu_end = (time.time(), _node_cpu(launch.pid, psutil))
        reader.join(timeout=5)
    finally:
        if launch.poll() is None:
            launch.terminate()
        listener.close()
    if launch.returncode != 0 or running_since is None:
        raise RuntimeError("the teleop graph did not run cleanly:\n" + "".join(output[-30:]))
    window = (running_since + WARM_UP_S, running_since + duration_s - 1.0)

    def steady(node):
        return [values for stamp, values in samples.get(node, []) if window[0] <= stamp <= window[1]]

    def counter(node, key):
        return [(stamp, float(values[key])) for stamp, values in samples.get(node, []) if key in values]

    published = counter("leader_arm", "published /leader/joint_states")
    received = counter("follower_arm", "leader_joint_states received")
    sent = _interpolate(published, window[1]) - _interpolate(published, window[0])
    got = _interpolate(received, window[1]) - _interpolate(received, window[0])
    cpu = {}
    if cpu_start is not None and cpu_end is not None:
        cpu = {name: (cpu_end[1][name] - seconds) / (cpu_end[0] - cpu_start[0])
               for name, seconds in cpu_start[1].items() if name in cpu_end[1]}
    follower_totals = find_totals_line(work / "logs", "follower_arm") or ""
    since_start = re.search(r"latency leader_joint_states p50=([\d.]+)ms p99=([\d.]+)ms", follower_totals)
    histograms = [(stamp, values["leader_joint_states latency_histogram"])
                  for stamp, values in samples.get("follower_arm", [])
                  if "leader_joint_states latency_histogram" in values and window[0] <= stamp <= window[1]]
    in_window = (parse_histogram(histograms[-1][1]) - parse_histogram(histograms[0][1])
                 if len(histograms) >= 2 else np.zeros(1))
    nodes = {}
    for name in ("leader_arm", "follower_arm", "wall_model", "tactile_sensor", "demonstrator", "recorder", "viewer"):
        if name == "viewer" and not view:
            continue
        windows = steady(name)
        if name == "recorder":  # messages per second over every recorded topic
            rate_key = "all topics"
            rates = [sum(float(v) for k, v in w.items() if k.endswith(" rate_hz")) for w in windows]
        else:
            rate_key = "loop_rate_hz" if name in LOOP_NODES else next(
                (k for k in (windows[0] if windows else {}) if k.endswith("rate_hz")), None)
            rates = [float(w[rate_key]) for w in windows if rate_key in w]
        nodes[name] = {"rate_hz": float(np.mean(rates)) if rates else None, "rate_of": rate_key,
                       "cpu_share": cpu.get(name)}
    per_node_rtf = {name: float(np.mean([float(w["realtime_factor"]) for w in steady(name) if "realtime_factor" in w]))
                    for name in LOOP_NODES}
    return {
        # The steady window's messages (from the follower's histograms in /diagnostics); the figures
        # since start include discovery and the first ticks.
        "latency_ms": {"p50": _finite_or_none(histogram_percentile_ms(in_window, 50)),
                       "p99": _finite_or_none(histogram_percentile_ms(in_window, 99)),
                       "p99_9": _finite_or_none(histogram_percentile_ms(in_window, 99.9)),
                       "max_bin": _finite_or_none(histogram_percentile_ms(in_window, 100)),
                       "over_2ms_share": (float(in_window[round(2e-3 / LATENCY_BIN_S):].sum() / in_window.sum())
                                          if in_window.sum() else None),
                       "messages": int(in_window.sum())},
        "latency_since_start_ms": {"p50": float(since_start.group(1)) if since_start else None,
                                   "p99": float(since_start.group(2)) if since_start else None},
        "recorded": record,
        "viewer": view,
        "composed": compose,
        "cpu_per_process": cpu,
        "rerun_server_cpu_share": cpu.get("rerun_server"),
        "drop_rate": max(0.0, 1.0 - got / sent) if sent > 0 else None,
        "realtime_factor": min(per_node_rtf.values()),
        "realtime_factor_per_node": per_node_rtf,
        "nodes": nodes,
        "cpu_total_share": sum(cpu.values()),
        "duration_s": duration_s,
        "steady_window_s": window[1] - window[0],
        "leader_states_sent_in_window": sent,
        "bag": str(work / "bag") if record else None,
        # The machine's own floor, measured before the graph started (see measure_stalls).
        "host_stalls": stalls,
        "bare_rclpy_pair_latency_ms": bare_pair,
        # The graph's tail over the machine's floor in the same run (the target is <= 1.5).
        "latency_p99_over_floor": (histogram_percentile_ms(in_window, 99) / bare_pair["p99"]
                                   if in_window.sum() else None),
    }


def _free_port_pair() -> int:
    """A port N with N + 1 free too (the viewer's page and its gRPC server), as the OS hands them out."""
    import socket

    for _ in range(50):
        with socket.socket() as first, socket.socket() as second:
            first.bind(("127.0.0.1", 0))
            port = first.getsockname()[1]
            try:
                second.bind(("127.0.0.1", port + 1))
            except OSError:
                continue
            return port
    raise RuntimeError("no two free consecutive ports found for the viewer")


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _node_cpu(launcher_pid: int, psutil) -> dict[str, float]:
    """CPU seconds (user + system) so far of each node process under the launcher, by node name (the
    viewer's Rerun server, its child, as ``rerun_server``; a process of several nodes by their names
    joined with ``+``)."""
    out = {}
    for child in psutil.Process(launcher_pid).children(recursive=True):
        try:
            cmdline = child.cmdline()
            times = child.cpu_times()
        except psutil.Error:
            continue
        if "--serve-web" in cmdline:
            out["rerun_server"] = times.user + times.system
        if "palpation_ros.nodes" in cmdline:
            names = cmdline[cmdline.index("palpation_ros.nodes") + 1:cmdline.index("--ros-args")]
            out["+".join(names)] = times.user + times.system
        for part in cmdline:
            if part.startswith("palpation_ros.nodes."):
                out[part.rsplit(".", 1)[1]] = times.user + times.system
    return out


def run(args) -> int:
    result = _measure(args)
    if args.json:
        print(json.dumps(result))
    else:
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
    if args.target == "graph" and args.view:
        runs = {}
        for view in (False, True):
            print(f"running the graph {'with' if view else 'without'} the viewer", file=sys.stderr, flush=True)
            runs["with_viewer" if view else "without_viewer"] = bench_graph(
                args.duration or 30.0, args.phantom, args.seed, record=not args.no_bag, view=view)
        return runs
    if args.target == "graph" and args.process_per_node:
        runs = {}
        for compose in (False, True):
            print(f"running the graph {'with each site in one process' if compose else 'with a process per node'}",
                  file=sys.stderr, flush=True)
            runs["composed" if compose else "per_node"] = bench_graph(
                args.duration or 30.0, args.phantom, args.seed, record=not args.no_bag, compose=compose)
        runs["cpu_composed_over_per_node"] = (runs["composed"]["cpu_total_share"] / runs["per_node"]["cpu_total_share"])
        return runs
    if args.target == "graph":
        return bench_graph(args.duration or 30.0, args.phantom, args.seed, record=not args.no_bag)
    if args.target == "link":
        from palpation_ros.sites.bench import bench_link

        return bench_link(_numbers("--delays", args.delays), _numbers("--loss", args.loss), args.duration or 20.0,
                          progress=True, compose=not args.process_per_node)
    if args.target == "messages":
        from palpation_ros.ros.message_costs import bench_messages

        return bench_messages(args.duration or 8.0, progress=lambda name: print(f"measured {name}", file=sys.stderr))
    return bench_sim(args.duration or 40.0, args.phantom, args.seed)


def _numbers(flag: str, text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{flag} takes comma-separated numbers, not '{text}'") from None
    if not values or any(not (math.isfinite(v) and v >= 0) for v in values):
        raise ValueError(f"{flag} takes numbers >= 0, not '{text}'")
    return values


def _print_link(result: dict) -> None:
    print(f"teleop graph split over two emulated sites, {result['duration_s']:.0f} s per setting")
    print(f"  {'asked':>6} {'loss':>5} {'one-way p50':>12} {'p99':>8} {'drops':>7} {'aligned':>8} {'raw':>7} "
          f"{'max F':>6} {'RTF':>6} {'CPU':>5}")
    for r in result["settings"]:
        w, t = r["one_way_ms"], r["tracking_rms_mm"]
        print(f"  {w['asked']:>4.0f}ms {r['loss_percent']:>4.1f}% {w['p50']:>10.2f}ms {w['p99']:>6.1f}ms "
              f"{r['drop_rate']:>7.2%} {t['aligned']:>6.2f}mm {t['raw']:>5.2f}mm {r['max_contact_force_n']:>5.1f}N "
              f"{r['realtime_factor']:>6.3f} {r['cpu_cores']:>5.2f}")


def _print_paths(result: dict) -> None:
    print(f"path models on {result['demonstrations']} demonstrations ({result['train_demonstrations']} "
          f"trained on, {result['epochs']} epochs, {result['threads']} thread, {result['layout']} layout)")
    print(f"  {'model':<6} {'training (s)':>13} {'rollout of ' + str(result['rollout_points']) + ' points (s)':>28}")
    for name, seconds in result["training_s"].items():
        print(f"  {name:<6} {seconds:>13.1f} {result['rollout_s'][name]:>28.2f}")
    print(f"  {'all':<6} {result['training_total_s']:>13.1f}")


def _print_flat(result: dict) -> None:
    width = max(map(len, result)) + 2
    for key, value in result.items():
        print(f"  {key:<{width}} {value:.4g}" if isinstance(value, float) else f"  {key:<{width}} {value}")


def _print_graph(result: dict) -> None:
    if "with_viewer" in result:  # --view: both runs, then the difference the viewer makes
        for run in ("without_viewer", "with_viewer"):
            _print_graph(result[run])
            print()
        off, on = result["without_viewer"], result["with_viewer"]
        print("the viewer's cost (with - without)")
        print(f"  real-time factor           {off['realtime_factor']:.3f} -> {on['realtime_factor']:.3f}")
        print(f"  drop rate                  {off['drop_rate']:.4%} -> {on['drop_rate']:.4%}")
        print(f"  CPU (share of one core)    {off['cpu_total_share']:.2f} -> {on['cpu_total_share']:.2f}, of which the "
              f"viewer node {on['nodes']['viewer']['cpu_share'] or 0.0:.2f} and its rerun server "
              f"{on['rerun_server_cpu_share'] or 0.0:.2f}")
        return
    if "per_node" in result:  # --process-per-node: a process per node, then a process per site
        for run in ("per_node", "composed"):
            _print_graph(result[run])
            print()
        apart, together = result["per_node"], result["composed"]
        print("a process per node -> each site's nodes in one process")
        print(f"  CPU (share of one core)    {apart['cpu_total_share']:.2f} -> {together['cpu_total_share']:.2f} "
              f"(x {result['cpu_composed_over_per_node']:.2f})")
        print(f"  real-time factor           {apart['realtime_factor']:.3f} -> {together['realtime_factor']:.3f}")
        print(f"  latency p50 / p99          {apart['latency_ms']['p50']} / {apart['latency_ms']['p99']} ms -> "
              f"{together['latency_ms']['p50']} / {together['latency_ms']['p99']} ms")
        return
    print(f"teleop graph over DDS, {result['steady_window_s']:.0f} s steady window, "
          f"{'recorded' if result['recorded'] else 'not recorded'}, {'with' if result['viewer'] else 'without'} the viewer"
          + (", each site's nodes in one process" if result["composed"] else ""))
    latency, since_start = result["latency_ms"], result["latency_since_start_ms"]
    print(f"  leader → follower latency  p50 {latency['p50']} ms, p99 {latency['p99']} ms, p99.9 {latency['p99_9']} ms "
          f"({latency['messages']} messages; since start p99 {since_start['p99']} ms)")
    if latency["over_2ms_share"] is not None:
        print(f"  messages later than 2 ms   {latency['over_2ms_share']:.3%}")
    print(f"  drop rate                  {result['drop_rate']:.4%}")
    print(f"  real-time factor           {result['realtime_factor']:.3f}")
    print(f"  CPU (share of one core)    {result['cpu_total_share']:.2f} in all")
    stalls = result["host_stalls"]
    print(f"  host stalls, idle, {stalls['seconds']:.0f} s     {stalls['lost_share']:.2%} of the time lost; "
          f"{stalls['stalls_over_2ms']} stalls > 2 ms, {stalls['stalls_over_10ms']} > 10 ms, longest {stalls['max_ms']:.1f} ms")
    bare = result["bare_rclpy_pair_latency_ms"]
    print(f"  bare rclpy pair, idle      p50 {bare['p50']:.2f} ms, p99 {bare['p99']:.2f} ms, "
          f"{bare['over_2ms_share']:.2%} later than 2 ms ({bare['messages']} messages, no graph running)")
    if result["latency_p99_over_floor"] is not None:
        print(f"  graph p99 / bare pair p99  {result['latency_p99_over_floor']:.2f}")
    for name, node in result["nodes"].items():
        rate = "-" if node["rate_hz"] is None else f"{node['rate_hz']:.1f} Hz ({node['rate_of']})"
        share = "-" if node["cpu_share"] is None else f"{node['cpu_share']:.2f}"
        print(f"    {name:<16} {rate:<44} CPU {share}")
    for name, share in result["cpu_per_process"].items():
        if "+" in name:
            print(f"    process {name}: CPU {share:.2f}")


def _print_sim(result: dict) -> None:
    print(f"lockstep rig on {result['phantom']}, {result['simulated_s']:.0f} simulated s on CPU {result['cpu']}, "
          f"in contact {100 * result['contact_share']:.0f} % of the time")
    print(f"  real-time factor   {result['realtime_factor']:.2f}")
    print(f"  step               {result['step_us']:.1f} µs")
    for part, us in result["part_step_us"].items():
        print(f"    {part:<16} {us:.1f} µs")


def _print_messages(result: dict) -> None:
    print(f"one {result['rate_hz']:.0f} Hz JointState stream between two processes, CPU share of one core "
          f"over {result['seconds']:.0f} s each")
    for key, value in result.items():
        if isinstance(value, float) and key not in ("seconds", "rate_hz"):
            print(f"  {key:<28} {value:.3f}")
    for key in ("receive_us_per_message", "publish_us_per_message"):
        print(f"  {key}: " + ", ".join(f"{way} {us:.0f}" for way, us in result[key].items()))


def _print_examine(result: dict) -> None:
    from palpation_ros.examiner.bench import format_table

    print(format_table(result))


PRINTERS = {"paths": _print_paths, "explore": _print_flat, "heart": _print_flat, "graph": _print_graph,
            "sim": _print_sim, "messages": _print_messages, "link": _print_link, "examine": _print_examine}
