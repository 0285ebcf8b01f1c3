"""What a running graph listens on: by default nothing of it can be reached from another host.

``palpation launch teleop`` runs with the recorder. While it starts and while it runs, every socket
of the launcher and of its children (the nodes' processes, the recorder) is read from /proc
(psutil) and each local address must be loopback (127.0.0.0/8, ::1): Fast DDS on shared memory and
on 127.0.0.1 only (config/fastdds.xml), nothing on 0.0.0.0 or on the machine's own address, which
a host on the same network could send to (this Fast DDS build has no security plugins). The run
must still be one: every topic of the contract in the bag, flowing through it.
"""
from __future__ import annotations

import ipaddress
import os
import socket
import subprocess
import sys

import psutil

from palpation_ros.bags import info
from palpation_ros.graph import SCENARIOS
from palpation_ros.graph.launcher import FASTDDS_PROFILE_VARIABLE

from domains import domain_id

DOMAIN_ID = domain_id(__name__)
DURATION_S = 10.0
TELEOP = SCENARIOS["teleop"]
LATCHED = ("/phantom/points", "/robot_description")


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


def test_a_running_graph_binds_nothing_outside_loopback(tmp_path):
    bag = tmp_path / "bag"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.pop(FASTDDS_PROFILE_VARIABLE, None)  # the default graph: the project's profile, not the caller's
    proc = subprocess.Popen([sys.executable, "-m", "palpation_ros.cli.main", "launch", "teleop", "--duration",
                             str(DURATION_S), "--bag", str(bag), "--domain-id", str(DOMAIN_ID)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    root = psutil.Process(proc.pid)
    seen, lines, samples_running = {}, [], 0
    try:
        for line in proc.stdout:  # a sample at each step of the start and at each progress line of the run
            lines.append(line)
            if line.startswith(("started ", "all ", "running:")):
                seen.update(bound_addresses(root))
                samples_running += line.startswith("running:")
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    out = "".join(lines)
    assert code == 0, out[-4000:]
    assert samples_running >= 2, out[-2000:]
    dds = [key for key in seen if key[0] == "udp"]
    assert len(dds) >= 4 * 3, seen  # the launcher's, the recorder's and both sites' DDS ports: it sampled
    outside = {f"{kind} {ip}:{port}": owner for (kind, ip, port), owner in seen.items()
               if not ipaddress.ip_address(ip).is_loopback}
    assert not outside, f"bound outside loopback: {outside}"

    topics = {t["name"]: t for t in info(bag)["topics"]}
    missing = sorted(set(TELEOP.expected_topics) - set(topics))
    assert not missing, missing
    for name in set(TELEOP.expected_topics) - set(LATCHED):  # each flowed through the run
        span_s = (topics[name]["last_ns"] - topics[name]["first_ns"]) / 1e9
        assert span_s > DURATION_S - 3.0 and topics[name]["count"] > 10 * DURATION_S, (name, topics[name])
