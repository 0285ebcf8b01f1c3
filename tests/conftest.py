"""Runs that several test modules read, made once per pytest run (they take real time on 2 cores).

- ``teleop_launch``: ``palpation launch teleop`` for 20 s with a bag, as a user launches it, every
  socket of the launcher and its children read at each step of the start and at each progress line
  (tests/test_graph.py reads the run and its bag, tests/test_bind.py the sockets, tests/test_view.py
  plays the bag into a recording);
- ``demos`` and ``model_file``: three scripted demonstrations (``palpation demos``, seeds 100-102,
  which the shipped model models/path_tcn.pt never saw: it saw 0-30) and a tiny TCN trained on them
  (``palpation train``): tests/test_learning.py's data set, the model tests/test_replay_graph.py
  replays, and the fresh demonstration whose start tests/test_unseen_phantom.py carries onto the dome.

The teleop run uses a ROS_DOMAIN_ID of its own (tests/domains.py).
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import psutil
import pytest

from domains import domain_id

TELEOP_S = 20.0
DEMO_S = 22.0
DEMO_SEED = 100  # the first of the three


def palpation(*args: str) -> list[str]:
    return [sys.executable, "-m", "palpation_ros.cli.main", *args]


def finished(proc: subprocess.Popen, timeout: float = 600) -> subprocess.CompletedProcess:
    """A started command's exit code and output, once it ends: within ``timeout`` s from now, which for
    commands started together is their own timeouts summed (they share the cores)."""
    out, err = proc.communicate(timeout=timeout)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.fixture
def start_palpation():
    """Starts ``palpation`` commands to run side by side: the suite is one process and leaves the second
    core idle. Read each with ``finished``; one still running when the test ends is killed."""
    started: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        started.append(subprocess.Popen(palpation(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        return started[-1]

    yield start
    for proc in started:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def bound_addresses(root: psutil.Process) -> dict[tuple[str, str, int], str]:
    """(kind, local address, port) -> owner, of every IPv4/IPv6 socket of ``root`` and its children."""
    out = {}
    for proc in [root, *root.children(recursive=True)]:
        try:
            owner = f"{' '.join(proc.cmdline()[2:4])} (pid {proc.pid})"
            sockets = proc.net_connections(kind="inet")
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            continue  # ended between the listing and the read
        for s in sockets:
            if s.laddr:
                kind = ("udp" if s.type == socket.SOCK_DGRAM else "tcp") + ("6" if s.family == socket.AF_INET6 else "")
                out[(kind, s.laddr.ip, s.laddr.port)] = owner
    return out


@dataclass
class TeleopLaunch:
    """The finished launch: its exit code and output, its bag, how long it took, the sockets seen."""
    result: subprocess.CompletedProcess
    bag: Path
    wall_s: float
    domain_id: int
    sockets: dict = field(default_factory=dict)  # bound_addresses() over the run
    samples_running: int = 0  # of them, taken at a progress line of the running graph


@pytest.fixture(scope="session")
def teleop_launch(tmp_path_factory) -> TeleopLaunch:
    bag = tmp_path_factory.mktemp("teleop") / "bag"
    run_domain = domain_id(__name__)
    env = dict(os.environ, ROS_DOMAIN_ID=str(run_domain), PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    # The default graph: the project's Fast DDS profile, not one of the caller's (test_bind reads its sockets).
    from palpation_ros.graph.launcher import FASTDDS_PROFILE_VARIABLE
    env.pop(FASTDDS_PROFILE_VARIABLE, None)
    start = time.monotonic()
    proc = subprocess.Popen(palpation("launch", "teleop", "--duration", str(TELEOP_S), "--bag", str(bag),
                                      "--domain-id", str(run_domain)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    root = psutil.Process(proc.pid)
    errors: list[str] = []
    reader = threading.Thread(target=lambda: errors.extend(proc.stderr), daemon=True)
    reader.start()
    launch = TeleopLaunch(None, bag, 0.0, run_domain)
    lines = []
    try:
        for line in proc.stdout:  # a sample at each step of the start and at each progress line of the run
            lines.append(line)
            if line.startswith(("started ", "all ", "running:")):
                launch.sockets.update(bound_addresses(root))
                launch.samples_running += line.startswith("running:")
        code = proc.wait(timeout=150)
    finally:
        if proc.poll() is None:
            proc.kill()
            code = proc.wait()
    reader.join(10)
    launch.wall_s = time.monotonic() - start
    launch.result = subprocess.CompletedProcess(proc.args, code, "".join(lines), "".join(errors))
    return launch


@pytest.fixture(scope="session")
def demos(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("demos")
    # Two workers: the rig is one core, and the suite leaves the other idle meanwhile.
    result = subprocess.run(palpation("demos", "--count", "3", "--phantom", "silicone_block", "--out", str(out),
                                      "--seed", str(DEMO_SEED), "--duration", str(DEMO_S), "--workers", "2"),
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert "wrote 3 demonstration bags" in result.stdout
    return out


@pytest.fixture(scope="session")
def model_file(demos, tmp_path_factory) -> Path:
    """A TCN of two epochs (seed 3) on the demonstrations: two for training, one held out."""
    path = tmp_path_factory.mktemp("model") / "tiny.pt"
    result = subprocess.run(palpation("train", "--bags", str(demos), "--model", "tcn", "--out", str(path),
                                      "--epochs", "2", "--seed", "3"),
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return path
