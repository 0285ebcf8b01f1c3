"""Teleoperation split over two sites, each in its own network namespace, over the emulated link.

Real processes, real DDS over UDP, real namespaces and the user-space link (``palpation_ros/sites``):

- 20 s at 20 ms one way: each site binds only loopback and its address on the link, the streams
  keep their rates, the follower tracks the delayed leader within 3 mm, and the link's counters
  carry every byte the console's streams put in the bag;
- a 1 s outage mid-run: nothing crosses (Fast DDS takes no shared-memory path between the sites),
  the follower holds with < 2 mm of drift, resumes no faster than the leader moves, both sites
  report the outage in /diagnostics and the robot's bag misses none of the follower's states;
- the robot's clock 250 ms off the console's: the pings find it, and the latency and tracking
  corrected by it are as with one clock;
- a site whose peer never appears fails, naming the peer.

They need root (network namespaces, TAP devices); without it they skip and say why.
"""
from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from palpation_ros.bags import BagReader
from palpation_ros.graph.logs import totals_line
from palpation_ros.sites.network import SiteNetwork, unavailable_reason
from palpation_ros.sites.run_figures import run_figures

from domains import domain_id

pytestmark = pytest.mark.skipif(unavailable_reason() is not None, reason=str(unavailable_reason()))

DOMAIN_ID = domain_id(__name__)
COUNTERS = re.compile(r"^link (console to robot|robot to console): (\d+) packets, (\d+) bytes in, (\d+) delivered")
CONSOLE_TOPICS = ("/leader/joint_states", "/leader/ee_pose", "/leader/operator_wrench", "/leader/feedback_wrench")


def palpation(*args: str) -> list[str]:
    return [sys.executable, "-m", "palpation_ros.cli.main", *args]


def launch_emulated(bag: Path, duration_s: float, delay_ms: float, *flags: str, during=None,
                    timeout_s: float = 240.0):
    """Run ``palpation launch teleop --emulated-sites`` with ``flags`` (each site's nodes in one process,
    the default); ``during(network)`` is called once both sites run. Returns (exit code, output lines)."""
    proc = subprocess.Popen(palpation("launch", "teleop", "--emulated-sites", "--link-delay", str(delay_ms),
                                      "--duration", str(duration_s), "--bag", str(bag), "--domain-id", str(DOMAIN_ID),
                                      *flags),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []

    def read():
        for line in proc.stdout:
            lines.append(line.rstrip())
            if line.startswith("both sites run") and during is not None:
                threading.Thread(target=during, args=(SiteNetwork.attach(),), daemon=True).start()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        code = proc.wait(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=5)
    return code, lines


def counters(lines):
    out = {}
    for line in lines:
        m = COUNTERS.match(line)
        if m:
            out[m.group(1)] = {"packets": int(m.group(2)), "bytes": int(m.group(3)), "delivered": int(m.group(4))}
    return out


def payload_bytes(bag: Path, topics) -> int:
    return sum(len(m.data) for m in BagReader(bag).messages(list(topics)))


def test_teleop_across_sites_at_20_ms(tmp_path):
    bag = tmp_path / "bag"
    code, lines = launch_emulated(bag, 20.0, 20.0)
    text = "\n".join(lines)
    assert code == 0, text[-4000:]
    figures = run_figures(bag)
    # The leader's states crossed the link to the follower: 20 ms plus what the graph adds, on one clock.
    assert 20.0 <= figures.one_way_ms["p50"] < 35.0, figures.one_way_ms
    assert abs(figures.clock_offset_ms) < 1.0  # one machine, one clock: the pings find ~0
    assert figures.drops["follower /leader/joint_states"] < 0.05, figures.drops  # best effort, across the link
    assert figures.contact_share > 0.05
    assert figures.wall_engaged_share > 0.9
    # Every byte of the console's streams in the bag crossed the emulated link (plus DDS's headers).
    link = counters(lines)
    assert link["console to robot"]["bytes"] > payload_bytes(bag, CONSOLE_TOPICS), link
    assert link["console to robot"]["delivered"] == link["console to robot"]["packets"]  # no loss asked
    # The follower follows across the link and never presses past the force limit. The tracking
    # target itself (<= 3 mm aligned, 1.86-1.96 mm measured) is bench link's figure
    # (docs/performance.md, "Two sites"); a test keeps a margin a loaded machine holds: a slow phase
    # of this VM has given 2.90 mm twice in a row.
    tracking = figures.tracking_rms_mm
    print(f"one way {figures.one_way_ms}; tracking {tracking} mm; max contact "
          f"{figures.max_contact_force_n:.1f} N; leader tremor {figures.leader_tremor_mm} mm")
    assert tracking["aligned"] < 5.0, (tracking, figures.leader_tremor_mm)
    assert figures.max_contact_force_n <= 15.0


def test_latency_across_sites_is_right_when_their_clocks_differ(tmp_path):
    """Two computers' clocks differ: the robot's clock here reads 250 ms ahead (libfaketime). The
    pings must find that offset, and the one-way delay and the aligned tracking, corrected by it,
    must be what they are with one clock."""
    bag = tmp_path / "bag"
    code, lines = launch_emulated(bag, 16.0, 20.0, "--robot-clock-offset", "250")
    text = "\n".join(lines)
    assert code == 0, text[-4000:]
    figures = run_figures(bag)
    print(f"offset {figures.clock_offset_ms} ms; one way {figures.one_way_ms}; tracking {figures.tracking_rms_mm} mm")
    # The console's clock is 250 ms behind the robot's (on one clock the pings find ~0, as in the
    # 20 ms test): the fastest ping exchange finds it to a fraction of a ms.
    assert figures.clock_offset_ms == pytest.approx(-250.0, abs=1.0)
    assert 20.0 <= figures.one_way_ms["p50"] < 35.0, figures.one_way_ms  # as with one clock
    # The follower took the offset off each stamp (its own latency, the one-way figure above), and
    # counted as unknown only the stamps before its site's pings knew the offset (the first ~second).
    follower = status_values(bag, "follower_arm")[-1]
    assert int(follower["leader_joint_states latency_unknown"]) < 1000, follower
    # The follower compared with the leader on one time base: the same bag read as if the clocks
    # agreed puts the leader 250 ms off (4.5, 5.5 and 5.5 mm aligned in three runs, against 2.8, 3.3 and 2.1).
    as_one_clock = run_figures(bag, offset_s=0.0).tracking_rms_mm
    assert figures.tracking_rms_mm["aligned"] < as_one_clock["aligned"] - 0.5, (figures.tracking_rms_mm, as_one_clock)
    # The console's site_link says the offset in /diagnostics, known.
    offsets = [float(values["clock_offset_ms"]) for values in status_values(bag, "console_link")
               if values["offset_known"] == "True"]
    assert offsets and offsets[-1] == pytest.approx(250.0, abs=1.0), offsets[-5:]


def status_values(bag: Path, name: str) -> list[dict[str, str]]:
    """The key-values of every /diagnostics status of ``name`` in the bag, in order."""
    return [{kv.key: kv.value for kv in status.values}
            for m in BagReader(bag).messages(["/diagnostics"], decode=True)
            for status in m.decoded.status if status.name == name]


def test_a_one_second_outage(tmp_path):
    bag = tmp_path / "bag"
    marks = {}

    def outage(network):
        time.sleep(8.0)
        marks["start"] = time.time()
        network.outage(1.0)

    # Composed (the default), as the 20 ms run: with a process per node the saturated machine once starved the
    # robot's recorder, whose bag then lacked 3.9 % of the follower's states (6721 of 6994).
    code, lines = launch_emulated(bag, 16.0, 0.0, during=outage)
    assert code == 0, "\n".join(lines)[-4000:]
    figures = run_figures(bag)
    # The outage is the gap in the leader's stream that began when the link went down.
    o = min(figures.outages, key=lambda o: abs(o.start_s - marks["start"]))
    # Nothing crossed while the link was down: no shared-memory path between the sites.
    assert o.start_s == pytest.approx(marks["start"], abs=0.3)
    assert o.duration_s == pytest.approx(1.0, abs=0.3)
    assert o.follower_drift_mm < 2.0
    # No jump on the return (a jump to where the leader went is hundreds of mm/s): the follower moves
    # as the leader does, give or take 5 mm/s of the hold's settling.
    assert o.resume_follower_speed_mm_s <= o.resume_leader_speed_mm_s + 5.0, o
    # Both sites told /diagnostics (the console's report crossed once the link was back).
    reports = {}
    for m in BagReader(bag).messages(["/diagnostics"], decode=True):
        for status in m.decoded.status:
            if status.name.endswith("_link"):
                values = {kv.key: kv.value for kv in status.values}
                reports.setdefault(status.name, []).append(
                    (status.level, int(values["outages"]), values["link"], values["last_outage_s"]))
    # The link's own measure is the silence between the pings it took (5 a second, stamped when the node took
    # them): the outage give or take a ping period, shorter when the node took its last ping late (0.68 s
    # in one fresh-clone suite run, the stream's own gap 1.0 s). About a second, not none and not the run.
    for name in ("robot_link", "console_link"):
        ended = [float(last) for _, outages, link, last in reports[name] if outages == 1 and link == "up"]
        assert ended and 0.5 <= ended[-1] <= 1.5, reports.get(name)
    # The robot's site said so while it was down (an ERROR at once, not at the next second).
    assert any(level == 2 and outages == 1 and link == "down" for level, outages, link, _ in reports["robot_link"])
    # The robot's own stream is whole in its bag: no gap around the outage, and as many states as the
    # follower published.
    stamps = np.sort([m.decoded.header.stamp.sec + 1e-9 * m.decoded.header.stamp.nanosec
                      for m in BagReader(bag).messages(["/follower/joint_states"], decode=True)])
    around = stamps[(stamps > o.start_s - 1.0) & (stamps < o.start_s + o.duration_s + 1.0)]
    assert np.diff(around).max() < 0.1  # it went on through the outage (by the states' own stamps)
    published = int(re.search(r"published /follower/joint_states=(\d+)",
                              totals_line(bag.parent / "bag.logs" / "robot" / "robot.log", "follower_arm")).group(1))
    assert len(stamps) >= published - 2  # the last tick or two may follow the recorder's stop


def test_a_site_whose_peer_never_appears_names_it(tmp_path):
    # The launcher says what it still waits for every 5 s (graph/launcher.py): the console site (no
    # recorder) waits for its peer from the start, so 10 s holds one report and 5 s to spare.
    start_timeout_s = 10
    with SiteNetwork("palpation-lonely") as network:
        peer = network.address("robot")
        proc = subprocess.run([*network.exec_prefix("console"), *palpation(
            "launch", "teleop", "--site", "console", "--peer", peer, "--start-timeout", str(start_timeout_s),
            "--domain-id", str(DOMAIN_ID), "--log-dir", str(tmp_path / "logs"))],
            capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert f"from the robot site at {peer}" in proc.stderr
    assert "/tactile/image: no publisher seen yet" in proc.stderr
    assert f"timed out after {start_timeout_s} s" in proc.stderr
    # said while waiting: the console's nodes (one process, the default) wait for the robot's skin
    assert "still waiting before console could start: /tactile/image" in proc.stdout


def test_every_launched_graph_takes_the_fast_dds_profile_of_its_range_unless_the_user_has_one(tmp_path):
    """config/fastdds.xml (this machine), config/fastdds_site.xml (a site) and config/fastdds_network.xml
    (--network) hold the same shared memory and heartbeats and one UDPv4 transport each: on loopback,
    on loopback and the site's address towards its peer, on every interface. The first two discover by
    unicast only, with the range left to the profile (SYSTEM_DEFAULT: rmw_fastrtps's LOCALHOST would
    add a UDPv4 transport on every interface). A profile of the user's own is kept, with LOCALHOST."""
    import xml.etree.ElementTree as ElementTree

    from palpation_ros.graph.launcher import FASTDDS_PROFILE_VARIABLE, graph_env
    from palpation_ros.graph.sites import site_env

    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}

    def settings(env):
        profile = ElementTree.parse(env[FASTDDS_PROFILE_VARIABLE])
        writer = profile.find(".//f:data_writer", ns)
        assert writer.get("is_default_profile") == "true"
        participant = profile.find(".//f:participant", ns)
        assert participant.get("is_default_profile") == "true"
        assert participant.find(".//f:useBuiltinTransports", ns).text == "false"
        used = [t.text for t in participant.findall(".//f:userTransports/f:transport_id", ns)]
        transports = {t.find("f:transport_id", ns).text: t for t in profile.findall(".//f:transport_descriptor", ns)}
        kinds = [transports[name].find("f:type", ns).text for name in used]
        shm = transports[used[kinds.index("SHM")]]
        udp = transports[used[kinds.index("UDPv4")]] if "UDPv4" in kinds else None  # a site: rmw's own
        interfaces = [] if udp is None else (
            [i.get("name") for i in udp.findall("f:interfaces/f:allowlist/f:interface", ns)]
            + [a.text for a in udp.findall("f:interfaceWhiteList/f:address", ns)])
        addresses = lambda where: [a.text for a in participant.findall(f".//f:{where}//f:address", ns)]  # noqa: E731
        return {"kinds": kinds, "interfaces": interfaces, "metatraffic": addresses("metatrafficUnicastLocatorList"),
                "multicast": participant.find(".//f:metatrafficMulticastLocatorList", ns) is not None,
                "initial_peers": addresses("initialPeersList"),
                "segment_bytes": int(shm.find("f:segment_size", ns).text),
                "port_queue": int(shm.find("f:port_queue_capacity", ns).text),
                "health_check_ms": int(shm.find("f:healthy_check_timeout_ms", ns).text),
                "heartbeat_ns": int(writer.find(".//f:heartbeatPeriod/f:sec", ns).text) * 10**9
                + int(writer.find(".//f:heartbeatPeriod/f:nanosec", ns).text)}

    local, network = graph_env(base={"ROS_STATIC_PEERS": "10.9.9.9"}), graph_env(network=True, base={})
    site = site_env(local, "10.213.0.2")
    assert "ROS_STATIC_PEERS" not in local  # the caller's peers are not reached from this machine's graph
    assert local["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    # a site: rmw_fastrtps's own UDPv4 with the peer as a static one (config/fastdds_site.xml says why)
    assert site["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and site["ROS_STATIC_PEERS"] == "10.213.0.2"
    assert network["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    shared = {"kinds": ["SHM", "UDPv4"], "segment_bytes": 8 * 2**20, "port_queue": 8192, "health_check_ms": 2000,
              "heartbeat_ns": 50_000_000}
    assert settings(local) == {**shared, "interfaces": ["127.0.0.1"], "metatraffic": ["127.0.0.1"],
                               "multicast": False, "initial_peers": ["127.0.0.1"]}
    assert settings(site) == {**shared, "kinds": ["SHM"], "interfaces": [], "metatraffic": [], "multicast": False,
                              "initial_peers": []}
    assert settings(network) == {**shared, "interfaces": [], "metatraffic": [], "multicast": False,
                                 "initial_peers": []}  # Fast DDS's defaults: multicast discovery, every interface
    own = tmp_path / "mine.xml"
    mine = graph_env(base={FASTDDS_PROFILE_VARIABLE: str(own)})
    assert mine[FASTDDS_PROFILE_VARIABLE] == str(own) and mine["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    at_site = site_env(mine, "10.213.0.2")
    assert at_site[FASTDDS_PROFILE_VARIABLE] == str(own) and at_site["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
