"""The two sites on one machine and the emulated link between them: real namespaces, a real emulator
process, real UDP probes sent from one site's namespace to the other's (palpation_ros.sites.probe).

Needs root (namespaces, TAP devices); skips and says why without it. The networks here have their
own names (ptest*), so they leave a `palpation` network of the same machine alone.
"""
import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

from palpation_ros.sites.link import LinkSettings
from palpation_ros.sites.network import STATE_DIR, SiteNetwork, SiteNetworkError, existing_namespaces, unavailable_reason
from palpation_ros.sites.probe import measure

pytestmark = pytest.mark.skipif(unavailable_reason() is not None, reason=str(unavailable_reason()))

FRAME_OVERHEAD_BYTES = 14 + 20 + 8  # Ethernet, IPv4 and UDP headers around a probe's payload
ARP_FRAME_BYTES = 42


@pytest.fixture(scope="module")
def network():
    with SiteNetwork("ptest", seed=7) as net:
        # Each site resolves the other's address once (ARP) before the tests time the link: otherwise the
        # first test's first ~50 ms of datagrams wait for that answer (41 of 1000 late at 20 ms alone).
        measure(net, "console", "robot", count=10, rate_hz=100)
        measure(net, "robot", "console", count=10, rate_hz=100)
        yield net


@pytest.fixture
def link(network):
    """The module's network, its link reset to no delay, no loss, up, after each test."""
    yield network
    network.set_link_up(True)
    network.set(delay_ms=0, jitter_ms=0, loss=0, rate_mbit=0)


def names_of(name: str) -> set[str]:
    return {f"{name}-console", f"{name}-robot", f"{name}-link"}


def test_each_site_has_its_own_address_and_nothing_else(link):
    for site in ("console", "robot"):
        devices = subprocess.run(["ip", "-n", link.namespace(site), "-j", "addr"], capture_output=True, text=True,
                                 check=True)
        addresses = {d["ifname"]: [a["local"] for a in d["addr_info"]] for d in json.loads(devices.stdout)}
        assert addresses == {"lo": ["127.0.0.1"], link.interface(site): [link.address(site)]}
        routes = json.loads(subprocess.run(["ip", "-n", link.namespace(site), "-j", "route"], capture_output=True,
                                           text=True, check=True).stdout)
        assert {r["dst"] for r in routes} == {"10.213.0.0/24", "224.0.0.0/4"}  # no way to the host or beyond
        assert all(r["dev"] == link.interface(site) for r in routes)
        unreachable = subprocess.run([*link.exec_prefix(site), sys.executable, "-c",
                                      "import socket; socket.socket(socket.AF_INET, socket.SOCK_DGRAM)"
                                      ".sendto(b'x', ('8.8.8.8', 9))"], capture_output=True, text=True)
        assert "Network is unreachable" in unreachable.stderr
    assert link.address("console") != link.address("robot")
    with pytest.raises(ValueError, match="unknown site 'patient'"):
        link.exec_prefix("patient")


MULTICAST_RECEIVER = """
import socket, struct, sys
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.bind(("", 47914))
sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, struct.pack("4s4s", socket.inet_aton("239.255.0.1"),
                                                                         socket.inet_aton("0.0.0.0")))
sock.settimeout(10)
print("ready", flush=True)
print(sock.recvfrom(100)[0].decode(), flush=True)
"""
MULTICAST_SENDER = """
import socket, time
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
for _ in range(20):
    sock.sendto(b"hello robot", ("239.255.0.1", 47914))
    time.sleep(0.05)
"""


def test_multicast_crosses_the_link(link):
    """DDS discovers peers by multicast unless given static peers: the link carries it (L2, one subnet)."""
    receiver = subprocess.Popen([*link.exec_prefix("robot"), sys.executable, "-c", MULTICAST_RECEIVER],
                                stdout=subprocess.PIPE, text=True)
    assert receiver.stdout.readline().strip() == "ready"
    subprocess.run([*link.exec_prefix("console"), sys.executable, "-c", MULTICAST_SENDER], check=True)
    out, _ = receiver.communicate(timeout=15)
    assert out.strip() == "hello robot"


@pytest.mark.parametrize("delay_ms", [0, 10, 50, 100])
def test_one_way_delay_is_what_was_asked(link, delay_ms):
    link.set(delay_ms=delay_ms)
    probe = measure(link, "console", "robot", count=300, rate_hz=300, drain_s=1.0)
    assert probe.received == 300
    print(f"asked {delay_ms} ms: p50 {probe.percentile_ms(50):.3f} ms, p99 {probe.percentile_ms(99):.3f} ms")
    assert abs(probe.percentile_ms(50) - delay_ms) <= 0.5
    back = measure(link, "robot", "console", count=100, rate_hz=200, drain_s=1.0)
    assert abs(back.percentile_ms(50) - delay_ms) <= 0.5  # both directions


def test_jitter_spreads_the_delay_evenly_around_it(link):
    link.set(delay_ms=20, jitter_ms=5)
    probe = measure(link, "console", "robot", count=1000, rate_hz=1000, drain_s=1.0)
    assert probe.received == 1000
    assert abs(probe.percentile_ms(50) - 20) <= 0.7
    # Uniform over 15-25 ms: p1 15.1, p99 24.9, each within the emulator's ±1 ms (a busy link is served once a
    # millisecond; sites/link.py) and a loaded machine's lateness. Measured p1 14.48 once in a full run.
    assert 14.0 <= probe.percentile_ms(1) <= 16.5 and 24.0 <= probe.percentile_ms(99) <= 26.5
    assert (np.diff(probe.sequence) < 0).any()  # frames leave by due time, so jitter reorders, as netem's does


def test_one_percent_loss_loses_one_percent(link):
    link.set(loss=0.01)
    before = link.counters()["console_to_robot"]
    probe = measure(link, "console", "robot", count=5000, rate_hz=2500, drain_s=0.5)
    after = link.counters()["console_to_robot"]
    print(f"asked 1 % loss: measured {probe.loss * 100:.2f} %")
    assert 0.005 <= probe.loss <= 0.015
    lost_frames = after["lost_packets"] - before["lost_packets"]
    assert probe.sent - probe.received <= lost_frames <= probe.sent - probe.received + 2  # + an ARP frame or two


def test_the_byte_counters_account_for_the_probe_traffic(link):
    before = link.counters()
    probe = measure(link, "console", "robot", count=500, rate_hz=1000, payload_bytes=200)
    after = link.counters()
    forward = {k: after["console_to_robot"][k] - before["console_to_robot"][k] for k in before["console_to_robot"]}
    probe_bytes = probe.received * (probe.payload_bytes + FRAME_OVERHEAD_BYTES)
    assert probe.received == 500
    assert 0 <= forward["delivered_bytes"] - probe_bytes <= 2 * ARP_FRAME_BYTES
    assert 0 <= forward["delivered_packets"] - probe.received <= 2
    backward = after["robot_to_console"]["delivered_bytes"] - before["robot_to_console"]["delivered_bytes"]
    assert backward <= 2 * ARP_FRAME_BYTES  # the probe is one-way: at most an ARP reply goes back


def test_with_the_link_down_nothing_passes(link):
    link.set_link_up(False)
    before = link.counters()["console_to_robot"]
    probe = measure(link, "console", "robot", count=200, rate_hz=400, drain_s=0.5)
    after = link.counters()["console_to_robot"]
    assert probe.received == 0
    assert after["delivered_packets"] == before["delivered_packets"]
    assert after["down_packets"] - before["down_packets"] >= 200
    assert not link.state()["link_up"]
    link.set_link_up(True)
    assert measure(link, "console", "robot", count=100, rate_hz=400).received == 100


def test_an_outage_drops_what_it_spans_and_ends_by_itself(link):
    link.set(delay_ms=10)
    outage_start_s = []

    def outage_after_half_a_second():
        time.sleep(0.5)
        outage_start_s.append(time.time())
        link.outage(1.0)

    before = link.counters()["console_to_robot"]
    probe = measure(link, "console", "robot", count=400, rate_hz=200, while_sending=outage_after_half_a_second)
    after = link.counters()["console_to_robot"]
    start = outage_start_s[0]
    # nothing sent during the outage (or in flight when it began) arrives; what was sent before and after does
    assert not ((probe.sent_s > start + 0.02) & (probe.sent_s < start + 0.98)).any()
    assert (probe.sent_s < start - 0.05).any() and (probe.sent_s > start + 1.05).any()
    lost = probe.sent - probe.received
    assert 0 < lost <= after["down_packets"] - before["down_packets"] <= lost + 2  # + an ARP frame or two
    assert link.state()["link_up"] and link.state()["outages"] >= 1


def test_settings_change_while_it_runs(link):
    changed_s = []

    def more_delay_after_a_second():
        time.sleep(1.0)
        changed_s.append(time.time())
        link.set(delay_ms=30)

    probe = measure(link, "console", "robot", count=400, rate_hz=200, while_sending=more_delay_after_a_second)
    assert probe.received == 400
    before, after = probe.sent_s < changed_s[0] - 0.01, probe.sent_s > changed_s[0] + 0.05
    assert before.sum() > 50 and after.sum() > 50
    assert np.median(probe.one_way_ms[before]) < 0.5
    assert abs(np.median(probe.one_way_ms[after]) - 30) <= 0.5


def test_the_rate_limit_paces_frames_by_their_size(link):
    link.set(rate_mbit=4)
    probe = measure(link, "console", "robot", count=300, rate_hz=1000, payload_bytes=1000)  # 8.3 Mbit/s offered
    assert probe.received == 300
    serialisation_s = (1000 + FRAME_OVERHEAD_BYTES) * 8 / 4e6
    spacing_s = (probe.arrival_s[-1] - probe.arrival_s[0]) / (probe.received - 1)
    assert spacing_s == pytest.approx(serialisation_s, rel=0.05)
    assert probe.percentile_ms(100) > 200  # a queue builds: 300 frames offered in 0.3 s take 0.63 s to pass


def test_the_emulator_cpu_cost_at_5000_frames_per_second(link):
    assert link.settings() == LinkSettings()
    emulator = psutil.Process(link.state()["pid"])
    cpu_before, wall_before = sum(emulator.cpu_times()[:2]), time.monotonic()
    probe = measure(link, "console", "robot", count=20000, rate_hz=5000, drain_s=0.5)
    cores = (sum(emulator.cpu_times()[:2]) - cpu_before) / (time.monotonic() - wall_before)
    rate_hz = probe.received / (probe.arrival_s[-1] - probe.arrival_s[0])
    print(f"emulator at {rate_hz:.0f} frames/s: {cores:.3f} cores")
    assert probe.received == probe.sent
    assert cores < 0.5


def test_a_silent_control_client_does_not_hold_up_the_frames(link):
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as silent:
        silent.connect(str(link.control_path))  # connects, then sends nothing
        probe = measure(link, "console", "robot", count=200, rate_hz=400)
        assert link.settings() == LinkSettings()  # other clients are still served
    assert probe.received == 200 and probe.percentile_ms(99) < 5.0


def test_bad_settings_are_refused_by_name(link):
    with pytest.raises(ValueError, match="loss is a fraction"):
        link.set(loss=3)
    with pytest.raises(ValueError, match="delay_ms must be >= 0"):
        link.set(delay_ms=-1)
    with pytest.raises(ValueError, match="unknown link settings"):
        link.set(latency_ms=5)
    assert link.settings() == LinkSettings()


def test_a_second_up_of_a_running_network_is_refused(network):
    with pytest.raises(SiteNetworkError, match="already up"):
        SiteNetwork("ptest").up()
    assert network.state()["link_up"]  # and the running one is untouched


def owner_process(name: str) -> subprocess.Popen:
    """A process that brings a network up and waits: the owner that the tests kill."""
    owner = subprocess.Popen([sys.executable, "-c", "import sys, time\n"
                              "from palpation_ros.sites.network import SiteNetwork\n"
                              f"SiteNetwork({name!r}).up(); print('up', flush=True); time.sleep(120)"],
                             stdout=subprocess.PIPE, text=True)
    assert owner.stdout.readline().strip() == "up"
    assert names_of(name) <= existing_namespaces()
    return owner


def wait_until(condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def test_down_and_a_killed_owner_leave_nothing_behind():
    SiteNetwork("ptestk").up().down()
    assert not names_of("ptestk") & existing_namespaces()

    owner = owner_process("ptestk")  # SIGKILL of the owner: its emulator sees it and cleans up
    emulator_pid = json.loads((STATE_DIR / "ptestk.json").read_text())["emulator_pid"]
    owner.kill()
    owner.wait()
    assert wait_until(lambda: not names_of("ptestk") & existing_namespaces() and not psutil.pid_exists(emulator_pid),
                      timeout_s=5.0)

    owner = owner_process("ptestk")  # both killed at once: the next up finds the stale set and removes it
    emulator_pid = json.loads((STATE_DIR / "ptestk.json").read_text())["emulator_pid"]
    os.kill(emulator_pid, signal.SIGKILL)
    owner.kill()
    owner.wait()
    assert wait_until(lambda: not psutil.pid_exists(emulator_pid), timeout_s=5.0)
    assert names_of("ptestk") <= existing_namespaces()  # left behind
    with SiteNetwork("ptestk") as again:
        assert measure(again, "robot", "console", count=50, rate_hz=200).received == 50
    assert not names_of("ptestk") & existing_namespaces()
    assert not (STATE_DIR / "ptestk.json").exists()


def test_the_command_line_brings_a_network_up_changes_it_and_takes_it_down():
    def palpation(*args):
        return subprocess.run([sys.executable, "-m", "palpation_ros.cli.main", "sites", *args, "--name", "ptestc"],
                              capture_output=True, text=True)

    up = palpation("up", "--delay-ms", "5", "--loss", "1%")
    assert up.returncode == 0, up.stderr
    assert "ip netns exec ptestc-robot" in up.stdout
    try:
        assert palpation("set", "--delay-ms", "25").returncode == 0
        state = json.loads(palpation("status", "--json").stdout)
        assert state["settings"]["delay_ms"] == 25 and state["settings"]["loss"] == 0.01
        assert state["sites"]["robot"]["address"] == "10.213.0.2"
        assert palpation("link", "down").returncode == 0
        assert not json.loads(palpation("status", "--json").stdout)["link_up"]
        refused = palpation("up")
        assert refused.returncode == 1 and "already up" in refused.stderr
    finally:
        down = palpation("down")
    assert down.returncode == 0, down.stderr
    assert not names_of("ptestc") & existing_namespaces()
    missing = palpation("status")
    assert missing.returncode == 2 and "site network 'ptestc' is not up" in missing.stderr
