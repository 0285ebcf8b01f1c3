"""What a running graph listens on: by default nothing of it can be reached from another host.

``palpation launch teleop`` runs with the recorder (tests/conftest.py's run, which tests/test_graph.py
reads too). While it starts and while it runs, every socket of the launcher and of its children (the
nodes' processes, the recorder) is read from /proc (psutil) and each local address must be loopback
(127.0.0.0/8, ::1): Fast DDS on shared memory and on 127.0.0.1 only (config/fastdds.xml), nothing on
0.0.0.0 or on the machine's own address, which a host on the same network could send to (this Fast
DDS build has no security plugins). The run must still be one: every topic of the contract in the
bag, flowing through it.
"""
from __future__ import annotations

import ipaddress

from palpation_ros.bags import info
from palpation_ros.graph import SCENARIOS

from conftest import TELEOP_S

TELEOP = SCENARIOS["teleop"]
LATCHED = ("/phantom/points", "/robot_description")


def test_a_running_graph_binds_nothing_outside_loopback(teleop_launch):
    out = teleop_launch.result.stdout
    assert teleop_launch.result.returncode == 0, out[-4000:] + teleop_launch.result.stderr[-2000:]
    assert teleop_launch.samples_running >= 2, out[-2000:]
    seen = teleop_launch.sockets
    dds = [key for key in seen if key[0] == "udp"]
    assert len(dds) >= 4 * 3, seen  # the launcher's, the recorder's and both sites' DDS ports: it sampled
    outside = {f"{kind} {ip}:{port}": owner for (kind, ip, port), owner in seen.items()
               if not ipaddress.ip_address(ip).is_loopback}
    assert not outside, f"bound outside loopback: {outside}"

    topics = {t["name"]: t for t in info(teleop_launch.bag)["topics"]}
    missing = sorted(set(TELEOP.expected_topics) - set(topics))
    assert not missing, missing
    for name in set(TELEOP.expected_topics) - set(LATCHED):  # each flowed through the run
        span_s = (topics[name]["last_ns"] - topics[name]["first_ns"]) / 1e9
        assert span_s > TELEOP_S - 3.0 and topics[name]["count"] > 10 * TELEOP_S, (name, topics[name])
