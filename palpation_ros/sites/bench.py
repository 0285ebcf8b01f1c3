"""``palpation bench link``: the teleop graph split over the two emulated sites, at each link setting.

For every (one-way delay, loss) pair it runs ``palpation launch teleop --emulated-sites`` for
``duration_s``, samples the CPU of every process of the run (both sites' nodes and launchers, and
the link emulator) over the steady part, and reads the figures from the robot's bag
(``sites/run_figures.py``) and the loops' real-time factors from the /diagnostics recorded there.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from palpation_ros.bags.reader import BagReader
from palpation_ros.graph.diagnostics import status_values
from palpation_ros.sites.run_figures import run_figures

WARM_UP_S = 4.0  # after both sites run: first contacts, caches
LOOP_NODES = ("leader_arm", "follower_arm")


def _cpu_seconds(pid: int) -> float:
    import psutil

    total = 0.0
    try:
        root = psutil.Process(pid)
        processes = [root, *root.children(recursive=True)]
    except psutil.Error:
        return 0.0
    for p in processes:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.Error:
            pass
    return total


def realtime_factors(bag: Path, after_s: float) -> dict[str, float]:
    """Mean real-time factor each loop node reported in /diagnostics after ``after_s`` (bag time)."""
    values: dict[str, list[float]] = {}
    for m in BagReader(bag).messages(["/diagnostics"], decode=True):
        if m.log_time_ns * 1e-9 < after_s:
            continue
        for status in m.decoded.status:
            if status.name in LOOP_NODES and "realtime_factor" in (reported := status_values(status)):
                values.setdefault(status.name, []).append(float(reported["realtime_factor"]))
    return {name: float(np.mean(v)) for name, v in values.items()}


def run_setting(delay_ms: float, loss_percent: float, duration_s: float, domain_id: int, workdir: Path,
                compose: bool = True) -> dict:
    bag = workdir / f"delay{delay_ms:g}_loss{loss_percent:g}"
    command = [sys.executable, "-m", "palpation_ros.cli.main", "launch", "teleop", "--emulated-sites",
               "--link-delay", str(delay_ms), "--link-loss", str(loss_percent), "--duration", str(duration_s),
               "--bag", str(bag), "--domain-id", str(domain_id)] + ([] if compose else ["--process-per-node"])
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    marks: dict[str, float] = {}
    lines: list[str] = []

    def read() -> None:
        for line in proc.stdout:
            lines.append(line.rstrip())
            if line.startswith("both sites run"):
                marks["running"] = time.monotonic()
                marks["running_wall"] = time.time()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    cpu = None
    while proc.poll() is None:
        if "running" in marks and "cpu0" not in marks and time.monotonic() > marks["running"] + WARM_UP_S:
            marks["cpu0"], marks["t0"] = _cpu_seconds(proc.pid), time.monotonic()
        if "cpu0" in marks and "cpu1" not in marks and time.monotonic() > marks["running"] + duration_s - 1.0:
            marks["cpu1"], marks["t1"] = _cpu_seconds(proc.pid), time.monotonic()
            cpu = (marks["cpu1"] - marks["cpu0"]) / (marks["t1"] - marks["t0"])
        time.sleep(0.05)
    reader.join(timeout=5)
    if proc.returncode != 0 or "running" not in marks:
        raise RuntimeError(f"the run at {delay_ms} ms, {loss_percent} % failed (exit code {proc.returncode}):\n"
                           + "\n".join(lines[-30:]))
    figures = run_figures(bag)
    rtf = realtime_factors(bag, marks["running_wall"] + WARM_UP_S)
    return {"delay_ms": delay_ms, "loss_percent": loss_percent,
            "one_way_ms": {"asked": delay_ms, "p50": figures.one_way_ms["p50"], "p99": figures.one_way_ms["p99"]},
            "drop_rate": figures.drops["follower /leader/joint_states"],
            "tracking_rms_mm": figures.tracking_rms_mm, "max_contact_force_n": figures.max_contact_force_n,
            "realtime_factor": min(rtf.values()) if rtf else float("nan"), "realtime_factors": rtf,
            "cpu_cores": cpu, "leader_tremor_mm": figures.leader_tremor_mm,
            "wall_engaged_share": figures.wall_engaged_share, "drops": figures.drops}


def bench_link(delays_ms, losses_percent, duration_s: float = 20.0, domain_id: int = 120, progress=None,
               compose: bool = True) -> dict:
    """Each (delay, loss) setting in turn; ``compose``: each site's nodes in one process (launch's default;
    False: ``--process-per-node``)."""
    from tqdm import tqdm

    settings = [(d, l) for l in losses_percent for d in delays_ms]
    results = []
    with tempfile.TemporaryDirectory(prefix="palpation-bench-link-") as workdir:
        for delay, loss in tqdm(settings, desc="link settings", unit="run", file=sys.stderr, disable=not progress):
            results.append(run_setting(delay, loss, duration_s, domain_id, Path(workdir), compose=compose))
    return {"duration_s": duration_s, "composed": compose, "settings": results}
