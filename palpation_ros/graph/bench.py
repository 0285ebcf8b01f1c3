"""``palpation bench graph``: the teleop graph over DDS, as ``palpation launch teleop`` runs it.

Latency, drops, real-time factor, per-node rate and CPU over the run's steady window, beside the
machine's own floor measured first (its stalls, and the same stream between two bare rclpy processes).
"""
from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from palpation_ros.graph.latency import LATENCY_BIN_S, histogram_percentile_ms, measure_stalls, parse_histogram
from palpation_ros.graph.launcher import graph_env
from palpation_ros.graph.logs import find_totals_line

LOOP_NODES = ("leader_arm", "follower_arm", "tactile_sensor")  # the nodes with a physics/sensor loop
WARM_UP_S = 4.0  # ignore the first seconds of a run: discovery, first contacts, JIT loading
STALL_PROBE_S = 5.0  # the busy loop that measures the machine's own stalls before the graph starts
BARE_PAIR_S = 10.0  # then two bare rclpy processes, the floor of the leader -> follower latency


def _interpolate(series: list[tuple[float, float]], t: float) -> float:
    """Value of a cumulative counter at time t from its (time, value) samples (linear)."""
    times, values = zip(*series)
    return float(np.interp(t, times, values))


def bench_graph(duration_s: float, phantom: str | None, seed: int, listener, floor, record: bool = True,
                view: bool = False, compose: bool = True) -> dict:
    """Run ``palpation launch teleop`` (with a bag unless ``record`` is False; with the viewer node when
    ``view``; each site's nodes in one process when ``compose``), listen to /diagnostics, time the
    processes' CPU. What needs rclpy comes from the caller: ``listener(name)`` (a
    ``ros.diagnostics_listener.DiagnosticsListener``: ``samples``, ``spin(s)``, ``close()``) and
    ``floor(seconds)`` (``ros.bare_pair.bare_pair_latency``).

    Latency is the follower's receive time minus the leader's header stamp for /leader/joint_states
    (percentiles over the steady window, from the follower's cumulative histograms in /diagnostics);
    drops compare, over the steady part of the run, what the leader published with what the follower
    received (both cumulative counters of /diagnostics, read at the same instants by interpolation); the real-time factor is the lowest of
    the physics loops' (simulated over wall seconds). Before the graph starts, the machine's own floor:
    its stalls (``host_stalls``) and the same stream between two bare rclpy processes.
    """
    import psutil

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
    bare_pair = floor(BARE_PAIR_S)
    listening = listener("bench_graph")
    samples = listening.samples
    launch = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    cpu_start = cpu_end = None  # (wall time, {node: CPU seconds})
    running_since = None
    output = []
    try:
        import threading

        reader = threading.Thread(target=lambda: output.extend(launch.stdout), daemon=True)
        reader.start()
        while launch.poll() is None:
            listening.spin(0.1)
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
        listening.close()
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
