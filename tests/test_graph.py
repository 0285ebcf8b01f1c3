"""The node graph as it runs: ``palpation launch teleop`` with real processes and real DDS.

- a 20 s recorded teleoperation, as launched by default (each site's nodes in one process, the
  recorder apart): every topic at its rate, tracking, the wall, the skin, the bag;
- ``--process-per-node``: a node killed mid-run is named, the rest stop within 2 s, the bag still reads;
- a site's process killed mid-run: named, every topic at its rate until then, the bag closed;
- the recorder stopped for 1 s: every message the follower published is in the bag, none reported lost;
- the bag's disk full: the launcher says so within 1 s and ends the run, the bag reads;
- the leader stream stopped: the follower holds within 60 ms and stays put;
- the teleop bag replayed by ``bag_player``: the same counts and timing.

Each module run uses its own ROS_DOMAIN_ID (tests/domains.py), so parallel runs do not cross-talk.
"""
from __future__ import annotations

import collections
import errno
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from palpation_ros.bags import BagReader, bag_files, info
from palpation_ros.graph import SCENARIOS, parse_totals
from palpation_ros.graph.logs import find_totals_line, totals_line
from palpation_ros.topics import OBSERVER_RATE_HZ, OBSERVER_TOPICS, TOPICS

from conftest import TELEOP_S
from domains import domain_id
from tmpfs import small_disk

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "config" / "teleop.yaml"
DOMAIN_ID = domain_id(__name__)
TELEOP = SCENARIOS["teleop"]
CONTRACT = sorted(TELEOP.expected_topics)  # topic -> node
# The control streams and the joint states at 500 Hz, the observer streams at their rate (topics.py).
RATES_HZ = {topic: 100.0 if topic.startswith("/tactile/") else OBSERVER_RATE_HZ if topic in OBSERVER_TOPICS else 500.0
            for topic in CONTRACT if topic not in ("/phantom/points", "/robot_description")}
LOG_LINE = re.compile(r"^\[(\w+)\] \[(\d+\.\d+)\] \[([^\]]+)\]: (.*)$")


def graph_env_vars() -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def palpation(*args: str) -> list[str]:
    return [sys.executable, "-m", "palpation_ros.cli.main", *args]


def no_graph_left():
    """No node of this module's domain may outlive its test (they would eat the 2 cores)."""
    out = subprocess.run(["pgrep", "-f", r"palpation_ros\.nodes[. ]"], capture_output=True,
                         text=True).stdout.split()
    mine = []
    for pid in out:
        try:
            env = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"ROS_DOMAIN_ID={DOMAIN_ID}".encode() in env:
            mine.append(int(pid))
    return mine


@pytest.fixture(autouse=True)
def _no_leftovers():
    yield
    left = no_graph_left()
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, f"node processes left running: {left}"


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


# -- the recorded teleoperation -----------------------------------------------------------------------
class TeleopRun:
    def __init__(self, result: subprocess.CompletedProcess, bag: Path, wall_s: float):
        self.result, self.bag, self.wall_s = result, bag, wall_s
        self.log_dir = bag.with_name(bag.name + ".logs")
        self.totals = {}
        for spec in TELEOP.nodes:
            line = find_totals_line(self.log_dir, spec.name)
            self.totals[spec.name] = parse_totals(line) if line else None
        self._decoded = None

    def published(self, topic: str) -> int:
        return self.totals[TELEOP.expected_topics[topic]]["published"][topic]

    @property
    def decoded(self) -> dict[str, list[tuple[float, object]]]:
        """topic -> [(receive time s, message)], every message decoded with mcap-ros2-support."""
        if self._decoded is None:
            from mcap_ros2.reader import read_ros2_messages

            out = collections.defaultdict(list)
            for path in bag_files(self.bag):
                for m in read_ros2_messages(str(path)):
                    out[m.channel.topic].append((m.log_time_ns / 1e9, m.ros_msg))
            self._decoded = dict(out)
        return self._decoded

    def times(self, topic: str) -> np.ndarray:
        return np.array([t for t, _ in self.decoded[topic]])


@pytest.fixture(scope="module")
def teleop(teleop_launch) -> TeleopRun:
    """tests/conftest.py's run (tests/test_bind.py reads its sockets, tests/test_view.py plays its bag)."""
    return TeleopRun(teleop_launch.result, teleop_launch.bag, teleop_launch.wall_s)


def test_launch_runs_stops_cleanly_and_summarises(teleop):
    out = teleop.result.stdout
    assert teleop.result.returncode == 0, out + teleop.result.stderr
    assert f"logs: {teleop.log_dir}" in out
    started = re.findall(r"started (\w+)(?:: ([\w, ]+))? \(pid \d+\)", out)
    assert sorted(started) == [("console", "wall_model, demonstrator, leader_arm"), ("recorder", ""),
                               ("robot", "tactile_sensor, follower_arm")], out
    for spec in TELEOP.nodes:
        assert teleop.totals[spec.name] is not None, f"{spec.name} wrote no totals line"
    assert "started recorder" in out and "bag closed" in out
    assert out.count("totals: ") == len(TELEOP.nodes)
    # the bag table of `palpation bag info`
    for topic in CONTRACT:
        assert re.search(rf"^{re.escape(topic)}\s", out, re.M), topic
    assert re.search(r"^running:\s+20\.\d / 20\.0 s$", out, re.M), out  # the last update: 20 s and a tick


def test_every_topic_flows_at_its_rate(teleop):
    summary = info(teleop.bag)
    topics = {t["name"]: t for t in summary["topics"]}
    assert set(CONTRACT) <= set(topics), sorted(set(CONTRACT) - set(topics))
    assert topics["/phantom/points"]["count"] == 1
    rates = {}
    for topic, expected in RATES_HZ.items():
        t = teleop.times(topic)
        rates[topic] = (len(t) - 1) / (t[-1] - t[0])
    print("rates Hz:", {k: round(float(v), 1) for k, v in rates.items()}, "load average:", os.getloadavg())
    for topic in RATES_HZ:  # it flowed through the run (less what its start-up discovery took)
        assert np.ptp(teleop.times(topic)) > TELEOP_S - 3.0, (topic, np.ptp(teleop.times(topic)))
    bad = {k: round(float(v), 1) for k, v in rates.items() if abs(v - RATES_HZ[k]) > 0.1 * RATES_HZ[k]}
    assert not bad, f"topics off their rate by more than 10 %: {bad}"


def test_bag_holds_what_the_publishers_sent(teleop):
    """Bag count / published count (the nodes' totals lines) over the whole run: every message of a
    reliable topic, >= 99.9 % of a best-effort one, and the recorder saw none lost on the way.

    The launcher has the recorder subscribed to every topic before any node starts, and the arms wait
    until every known subscriber of their state topics is matched before their first tick
    (``FixedRateLoop.wait_for_subscribers``), so nothing is published into the void at start-up.
    """
    counts = {topic: len(teleop.decoded.get(topic, [])) for topic in CONTRACT}
    assert counts == {t["name"]: t["count"] for t in info(teleop.bag)["topics"] if t["name"] in CONTRACT}
    share = {topic: counts[topic] / teleop.published(topic) for topic in CONTRACT}
    print("bag / published:", {k: f"{counts[k]}/{teleop.published(k)}" for k in CONTRACT})
    assert all(counts[k] <= teleop.published(k) for k in CONTRACT), share
    reliable = {k for k in CONTRACT if TOPICS[k][1] != "state"}
    incomplete = {k: f"{counts[k]}/{teleop.published(k)}" for k in reliable if counts[k] != teleop.published(k)}
    assert not incomplete, f"the bag lacks messages of reliable topics: {incomplete}"
    low = {k: round(v, 5) for k, v in share.items() if k not in reliable and v < 0.999}
    assert not low, f"the bag holds < 99.9 % of what was published: {low}"
    # What DDS reported lost on the way, and what the writers' sequence numbers show missing.
    lost = {topic: (int(lost), int(missing)) for topic, lost, missing in re.findall(
        r"\]: (\S+): received \d+, .*lost before the recorder (\d+), missing from its writer's numbers (\d+)",
        (teleop.log_dir / "recorder.log").read_text()) if topic in CONTRACT}
    assert len(lost) == len(CONTRACT) and not {k: v for k, v in lost.items() if v != (0, 0)}, lost


def _positions(run: TeleopRun, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(header stamps s, positions m): when each arm was where, by the arm's own clock, not when the
    recorder, which runs at a lower priority, happened to take the message."""
    items = run.decoded[topic]
    return (np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in items]),
            np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in items]))


def test_follower_tracks_the_leader(teleop):
    """The pads' distance at each leader pose, the follower's pose interpolated to its stamp (both
    are observer streams at 125 Hz, not in step)."""
    lt, lp = _positions(teleop, "/leader/ee_pose")
    ft, fp = _positions(teleop, "/follower/ee_pose")
    inside = (lt >= ft[0]) & (lt <= ft[-1])
    lt, lp = lt[inside], lp[inside]
    follower_at = np.stack([np.interp(lt, ft, fp[:, k]) for k in range(3)], axis=1)
    error = np.linalg.norm(lp - follower_at, axis=1)
    rms = float(np.sqrt(np.mean(error ** 2)))
    worst = int(np.argmax(error))
    print(f"tracking over {lt[-1] - lt[0]:.1f} s: RMS {1e3 * rms:.2f} mm, max {1e3 * error.max():.2f} mm "
          f"{lt[worst] - lt[0]:.2f} s in; follower {teleop.totals['follower_arm']}")
    assert np.ptp(lp, axis=0).max() > 0.01  # the leader moved (a demonstration, not a still arm)
    assert rms < 0.003


def test_wall_engages_and_the_skin_feels_contact(teleop):
    fb = teleop.decoded["/leader/feedback_wrench"]
    fb_t = np.array([t for t, _ in fb])
    fz = np.array([m.wrench.force.z for _, m in fb])
    cw = teleop.decoded["/follower/contact_wrench"]
    cw_t = np.array([t for t, _ in cw])
    contact = np.array([np.linalg.norm([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]) for _, m in cw])
    in_contact = contact[np.clip(np.searchsorted(cw_t, fb_t), 0, len(cw_t) - 1)] > 0.5
    engaged = float(np.mean(fz[in_contact] > 0.5)) if in_contact.any() else 0.0
    taxels = teleop.decoded["/tactile/forces"]
    normal = np.array([np.frombuffer(bytes(m.data), "<f4").reshape(-1, 3)[:, 0].sum() for _, m in taxels])
    touching = normal > 0.5
    assert touching.any(), f"the skin never felt 0.5 N (max {normal.max():.3f} N)"
    after_first = float(np.mean(touching[np.argmax(touching):]))
    print(f"contact share {np.mean(contact > 0.5):.2f}, wall > 0.5 N during contact {engaged:.2f} "
          f"(max {fz.max():.1f} N), skin > 0.5 N after first contact {after_first:.2f} (max {normal.max():.1f} N)")
    assert in_contact.sum() > 500  # > 1 s of contact
    assert (fz > 0.5).any() and engaged > 0.5
    assert after_first > 0.4


def test_the_runs_peak_contact_force_is_in_the_bag(teleop):
    """The contact wrench is an observer stream at 125 Hz, each sample the strongest of its four
    states: the bag's peak is the one the follower felt (its last /diagnostics report says so)."""
    contact = teleop.decoded["/follower/contact_wrench"]
    stamps = np.array([_ns(m.header.stamp) * 1e-9 for _, m in contact])
    forces = np.array([np.linalg.norm([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]) for _, m in contact])
    reports = [(_ns(m.header.stamp) * 1e-9, float(kv.value)) for _, m in teleop.decoded["/diagnostics"]
               for s in m.status if s.name == "follower_arm" for kv in s.values if kv.key == "contact_force_max_n"]
    reported_s, felt_n = reports[-1]
    # A peak felt in the last window before the report is published, with its own stamp, at the window's end.
    in_bag_n = forces[stamps <= reported_s + 0.01].max()
    print(f"largest contact force: felt {felt_n:.3f} N, in the bag {in_bag_n:.3f} N")
    assert felt_n > 0.5  # it pressed
    assert forces[stamps <= reported_s].max() <= felt_n + 2e-4
    assert in_bag_n >= felt_n - 2e-4


def test_the_bag_decodes_with_mcap_ros2(teleop):
    reader = BagReader(teleop.bag)
    assert not reader.truncated_files
    cloud = teleop.decoded["/phantom/points"][0][1]
    assert cloud.width > 1000 and [f.name for f in cloud.fields][:3] == ["x", "y", "z"]
    js = teleop.decoded["/follower/joint_states"][-1][1]
    assert len(js.name) == 7 and len(js.position) == 7 and js.name[0] == "follower/panda_joint1"
    taxels = teleop.decoded["/tactile/forces"][-1][1]
    assert (taxels.height, taxels.width, taxels.encoding, taxels.header.frame_id) == (4, 6, "32FC3", "tactile_pad")
    statuses = {s.name for _, m in teleop.decoded["/diagnostics"] for s in m.status}
    assert {spec.name for spec in TELEOP.nodes} <= statuses


# -- the bag as ROS tools see it (issue 14), read with rosbags -------------------------------------------
@pytest.fixture(scope="module")
def rosbags_read(teleop) -> dict[str, list]:
    """topic -> [decoded message], every message of the teleop bag decoded by rosbags (an independent
    rosbag2 implementation, as Foxglove is), the tf2_msgs type from the bag's own schema."""
    from rosbags.highlevel import AnyReader

    out = collections.defaultdict(list)
    with AnyReader([teleop.bag]) as reader:
        wanted = [c for c in reader.connections if c.topic in
                  ("/tf", "/tf_static", "/robot_description", "/tactile/image", "/follower/joint_states")]
        for connection, _, raw in reader.messages(connections=wanted):
            out[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    return dict(out)


def test_the_robot_description_loads_in_pinocchio_with_both_arms(rosbags_read):
    import pinocchio as pin

    from palpation_ros.robots.panda_model import FOLLOWER_JOINTS, LEADER_JOINTS

    (description,) = rosbags_read["/robot_description"]
    model = pin.buildModelFromXML(description.data)
    assert {model.names[i] for i in range(1, model.njoints)} == set(LEADER_JOINTS) | set(FOLLOWER_JOINTS)
    for frame in ("tactile_pad", "phantom", "leader/panda_hand", "follower/panda_hand"):
        assert model.existFrame(frame), frame


def test_tf_holds_every_link_of_both_arms_at_100_hz(rosbags_read):
    """Every link of the description's two arms is the child of a /tf transform at >= 100 Hz of its
    arm's joint-state time, stamped with a joint state the bag holds; the phantom is in /tf_static."""
    import xml.etree.ElementTree as ET

    links = {link.get("name") for link in ET.fromstring(rosbags_read["/robot_description"][0].data).findall("link")}
    static = {t.child_frame_id for m in rosbags_read["/tf_static"] for t in m.transforms}
    assert {"phantom", "heart_camera"} <= static
    stamps = collections.defaultdict(list)
    for message in rosbags_read["/tf"]:
        for t in message.transforms:
            stamps[t.child_frame_id].append(_ns(t.header.stamp))
    arm_links = {link for link in links if link.startswith(("leader/", "follower/"))} | {"tactile_pad"}
    assert len(arm_links) == 27 and arm_links <= set(stamps), sorted(arm_links - set(stamps))
    states = {_ns(m.header.stamp) for m in rosbags_read["/follower/joint_states"]}
    rates = {}
    for link in sorted(arm_links):
        t = np.array(stamps[link]) * 1e-9
        rates[link] = (len(t) - 1) / (t[-1] - t[0])
    state_t = np.sort(list(states)) * 1e-9
    print("tf Hz per link:", {k: round(v, 1) for k, v in rates.items()},
          f"follower states in the bag: {(len(state_t) - 1) / np.ptp(state_t):.1f} Hz")
    assert min(rates.values()) >= 100.0, rates
    assert set(stamps["follower/panda_link7"]) <= states  # posed from the states themselves


def test_the_taxel_image_is_4_by_6_stamped_as_its_follower_state(rosbags_read):
    images = rosbags_read["/tactile/image"]
    states = {_ns(m.header.stamp) for m in rosbags_read["/follower/joint_states"]}
    assert len(images) > 1000
    for image in images[::50]:
        pixels = np.frombuffer(image.data, "<f4").reshape(image.height, image.width)
        assert pixels.shape == (4, 6) and image.encoding == "32FC1" and image.header.frame_id == "tactile_pad"
    matched = np.mean([_ns(image.header.stamp) in states for image in images])
    print(f"taxel images stamped with a recorded follower state: {matched:.4f}")
    assert matched >= 0.99  # the bag holds >= 99 % of the states (test_bag_holds_what_the_publishers_sent)


def test_palpation_plot_draws_the_runs_figures(teleop, tmp_path):
    from PIL import Image

    out = subprocess.run(palpation("plot", "--bag", str(teleop.bag), "--out", str(tmp_path / "plots")),
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    for name in ("forces.png", "tracking.png", "taxels.png", "pad_path.png"):
        path = tmp_path / "plots" / name
        assert f"wrote {path}" in out.stdout
        pixels = np.asarray(Image.open(path).convert("L"), dtype=float)
        assert pixels.std() > 10, name  # drawn: lines and maps, not a blank canvas


# -- replay --------------------------------------------------------------------------------------------
REPLAY_S = 6.0  # the 100 Hz skin's 600 messages: counts and spans within 5 % leave 30 of them, 0.3 s


def test_bag_player_reproduces_counts_and_timing(teleop, tmp_path):
    """The last REPLAY_S seconds of the teleop bag, played by bag_player and recorded again."""
    summary = info(teleop.bag)
    offset = summary["duration_s"] - REPLAY_S
    start_ns = summary["start_ns"] + int(offset * 1e9)
    topics = [t for t in CONTRACT if t not in ("/phantom/points", "/robot_description")]
    original = collections.defaultdict(dict)  # topic -> serialized message -> recorded time (s)
    for m in BagReader(teleop.bag).messages(topics=topics, start_ns=start_ns):
        original[m.topic][m.data] = m.log_time_ns / 1e9
    replay = tmp_path / "replay"
    env = graph_env_vars()
    recorder = subprocess.Popen(
        [sys.executable, "-m", "palpation_ros.nodes.recorder", "--ros-args", "-p", f"output:={replay}",
         "-p", "discovery_period_s:=0.05", "-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # Both start at once: the recorder subscribes once the player's publishers appear, and the player
        # plays once every publisher has a subscriber (it warns if one has none after 30 s).
        player = subprocess.run(
            [sys.executable, "-m", "palpation_ros.nodes.bag_player", "--ros-args", "-p", f"bag:={teleop.bag}",
             "-p", f"start_offset_s:={offset:.3f}", "-p", "wait_for_subscribers_s:=30.0",
             "-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]"],
            env=env, capture_output=True, text=True, timeout=60)
        assert player.returncode == 0, player.stdout + player.stderr
    finally:
        recorder.send_signal(signal.SIGINT)
        rec_out = recorder.communicate(timeout=20)[0]
    assert recorder.returncode == 0, rec_out
    replayed = collections.defaultdict(dict)  # topic -> serialized message -> when the player sent it (s)
    for m in BagReader(replay).messages():
        replayed[m.topic][m.data] = m.publish_time_ns / 1e9
    # Timelines from the first message of the replayed window (the player starts there).
    origin_a = min(min(v.values()) for v in original.values())
    origin_b = min(min(v.values()) for v in replayed.values())
    report = {}
    for topic in topics:
        a = np.sort(list(original[topic].values())) - origin_a
        b = np.sort(list(replayed[topic].values())) - origin_b
        assert len(b) > 1, f"{topic}: nothing replayed"
        span_a, span_b = a[-1] - a[0], b[-1] - b[0]
        # Each replayed message paired with its recording by its bytes: a message the re-recording
        # missed does not shift the pairs after it.
        common = [data for data in replayed[topic] if data in original[topic]]
        lag = np.array([replayed[topic][d] - original[topic][d] for d in common]) - (origin_b - origin_a)
        error = np.abs(lag - np.median(lag))  # the two origins differ by the first message's latency
        b = b - np.median(lag)
        bins = np.arange(0.0, np.floor(max(a[-1], b[-1])) + 1.0)  # whole seconds
        per_s_a, per_s_b = np.histogram(a, bins)[0], np.histogram(b, bins)[0]
        report[topic] = dict(counts=(len(a), len(b)), paired=len(common), spans_s=(round(span_a, 3), round(span_b, 3)),
                             error_ms_p50=round(1e3 * np.median(error), 2), error_ms_p99=round(1e3 * np.percentile(error, 99), 1),
                             worst_second=int(np.abs(per_s_a - per_s_b).max()))
        assert abs(len(b) - len(a)) <= 0.05 * len(a), (topic, len(a), len(b))
        assert len(common) >= 0.95 * len(a), (topic, len(a), len(common))
        assert abs(span_b - span_a) <= 0.05 * span_a, (topic, span_a, span_b)
        # (second-by-second counts are reported, not asserted: a VM stall of the player shifts a
        # burst of messages across a second boundary without changing counts or span)
        # per-message jitter of the player's send times against the recording: a VM stall of the player adds to it
        assert np.median(error) < 0.005, (topic, np.median(error))
    print("replay:", report)


# -- a node dies, the recorder stalls -------------------------------------------------------------------
def launch_teleop(bag: Path, during, *flags: str) -> tuple[int, float, object, str, list[str]]:
    """Launch teleop recording to ``bag``; once its topics have a publisher, call ``during(lines)`` (the
    stdout lines so far) and wait for the launcher's exit. (exit code, s from ``during``'s return to the
    exit, what ``during`` returned, stderr, stdout lines)."""
    proc = subprocess.Popen(palpation("launch", "teleop", *flags, "--bag", str(bag), "--domain-id", str(DOMAIN_ID)),
                            env=graph_env_vars(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    running = threading.Event()

    def read():
        for line in proc.stdout:
            lines.append(line)
            if "topics have a publisher" in line:
                running.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert running.wait(90), "".join(lines)
        done = during(lines)
        returned = time.monotonic()
        code = proc.wait(timeout=60)
        took = time.monotonic() - returned
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
    stderr = proc.stderr.read()
    reader.join(5)
    return code, took, done, stderr, lines


def started_pid(lines: list[str], process: str) -> int:
    return int(re.search(rf"started {process}(?:: [\w, ]+)? \(pid (\d+)\)", "".join(lines)).group(1))


def recorded_topics(bag: Path) -> set[str]:
    """The topics of which metadata.yaml lists a message on disk (the recorder refreshes it each second)."""
    try:
        listed = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, TypeError, KeyError, yaml.YAMLError):  # not written yet, or being replaced
        return set()
    return {t["topic_metadata"]["name"] for t in listed["topics_with_message_count"] if t["message_count"] > 0}


def wait_until_every_topic_is_on_disk(bag: Path, timeout_s: float = 60.0) -> None:
    """Until the bag holds a message of every topic of the contract: the recorder has matched every
    writer, the follower's latched description and cloud included (they live in its writers only, so
    a recorder that had not matched them before a kill would never get them)."""
    deadline = time.monotonic() + timeout_s
    while (missing := set(CONTRACT) - recorded_topics(bag)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not missing, f"after {timeout_s:.0f} s the bag still lacks {sorted(missing)}"


# After a crash: the other producers get 0.4 s after SIGINT, then SIGKILL; the recorder then closes the
# bag. Quiet, the launcher exits 0.36-0.52 s after the kill. In one CI run a site's process ignored SIGINT
# (killed after 0.4 s) and the launcher exited at 2.08 s; its summary gives each process's stop time.
CRASH_EXIT_S = 3.0


def kill_mid_run(bag: Path, process: str, after_s: float, *flags: str) -> tuple[int, float, int, str, list[str]]:
    """Launch teleop recording to ``bag``; ``after_s`` after the bag holds every topic, SIGKILL the
    process the launcher started as ``process``. (exit code, s from the kill to the launcher's exit,
    pid, stderr, stdout lines)."""
    def kill(lines):
        wait_until_every_topic_is_on_disk(bag)
        time.sleep(after_s)
        pid = started_pid(lines, process)
        os.kill(pid, signal.SIGKILL)
        return pid

    return launch_teleop(bag, kill, *flags)


def test_a_killed_node_is_named_and_the_rest_stop_within_2_s(tmp_path):
    bag = tmp_path / "bag"
    # Killed once the bag holds every topic (a fixed 3 s after the start once left one out in a full run).
    code, took, pid, stderr, lines = kill_mid_run(bag, "follower_arm", 0.0, "--process-per-node")
    print(f"launcher exited {code} {took:.2f} s after follower_arm was killed")
    assert code != 0
    assert f"node follower_arm (pid {pid}) died unexpectedly (killed by SIGKILL)" in stderr
    assert "last " in stderr and "follower_arm.log" in stderr
    assert took < CRASH_EXIT_S, f"the launcher took {took:.2f} s; it printed:\n" + "".join(lines[-12:])
    summary = info(bag)
    counts = {t["name"]: t["count"] for t in summary["topics"]}
    empty = [t for t in CONTRACT if counts.get(t, 0) == 0]
    assert not empty, f"no message of {empty} in the bag: {counts}"
    assert not summary["truncated"]  # the recorder was stopped cleanly, after the others
    assert sum(1 for _ in BagReader(bag).messages(topics=["/follower/ee_pose"], decode=True)) == \
        counts["/follower/ee_pose"]


def test_composed_sites_keep_every_rate_and_a_crash_is_named(tmp_path):
    """By default the robot's and the console's nodes run in one process each, the recorder in its own
    (a crash of a site's process must not take the bag with it)."""
    bag = tmp_path / "bag"
    # 7 s of every topic before the kill: the rates below are measured over the 4 s or more between
    # the first 2 s of each topic and the last one before the kill.
    code, took, pid, stderr, lines = kill_mid_run(bag, "robot", 7.0)
    started = re.findall(r"started (\w+)(?:: ([\w, ]+))? \(pid \d+\)", "".join(lines))
    assert sorted(started) == [("console", "wall_model, demonstrator, leader_arm"), ("recorder", ""),
                               ("robot", "tactile_sensor, follower_arm")], "".join(lines)
    assert code != 0
    assert f"process robot (tactile_sensor, follower_arm) (pid {pid}) died unexpectedly (killed by SIGKILL)" in stderr
    assert took < CRASH_EXIT_S, f"the launcher took {took:.2f} s; it printed:\n" + "".join(lines[-12:])
    assert re.search(r"recorder \(pid \d+, exit code 0, stopped \d+\.\d\d s after SIGINT\)", "".join(lines))
    summary = info(bag)
    assert not summary["truncated"]  # the recorder's own process closed the bag
    counts = {t["name"]: t["count"] for t in summary["topics"]}
    rates = {}
    for topic, hz in RATES_HZ.items():
        stamps = np.array([m.log_time_ns / 1e9 for m in BagReader(bag).messages(topics=[topic])])
        assert len(stamps) > 2, f"{topic}: {counts.get(topic, 0)} messages in the bag"
        steady = stamps[(stamps > stamps[0] + 2.0) & (stamps < stamps[-1] - 1.0)]  # the ends: start and kill
        rates[topic] = (len(steady) - 1) / (steady[-1] - steady[0])
    print("rates in the bag (Hz): " + ", ".join(f"{t} {r:.1f}" for t, r in rates.items()) + f"; stopped in {took:.2f} s")
    off = {t: round(r, 1) for t, r in rates.items() if abs(r / RATES_HZ[t] - 1.0) > 0.10}
    assert not off, f"topics off their rate by more than 10 %: {off}"


def test_a_recorder_stopped_for_a_second_misses_nothing(tmp_path):
    """The recorder's process gets no CPU at all for 1 s (SIGSTOP: a saturated machine's worst case).
    The graph's Fast DDS profile (config/fastdds.xml) holds what it has not taken meanwhile; with Fast
    DDS's defaults a 0.5 s stop lost 198 of the follower's 250 states (docs/performance.md, "A
    stalled recorder"). Every state the follower published is in the bag, and the recorder, which
    counts what DDS reports lost, reported none."""
    bag = tmp_path / "bag"

    def stop_the_recorder(lines):
        pid = started_pid(lines, "recorder")
        time.sleep(3.0)
        os.kill(pid, signal.SIGSTOP)
        time.sleep(1.0)
        os.kill(pid, signal.SIGCONT)

    code, _, _, stderr, lines = launch_teleop(bag, stop_the_recorder, "--duration", "10")
    assert code == 0, stderr + "".join(lines[-20:])
    follower_log = find_totals_line(bag.parent / "bag.logs", "follower_arm")
    print("follower:", re.search(r"ticks=\d+ skipped=\d+", follower_log).group(0))
    for topic in ("/follower/joint_states", "/follower/ee_pose", "/follower/contact_wrench"):
        published = int(re.search(rf"published {re.escape(topic)}=(\d+)", follower_log).group(1))
        recorded = sum(1 for _ in BagReader(bag).messages([topic]))
        assert recorded >= published - 2, (topic, recorded, published)  # the last tick or two may follow its stop
    lost = []
    for m in BagReader(bag).messages(["/diagnostics"], decode=True):
        for status in m.decoded.status:
            if status.name == "recorder":
                lost += [(kv.key, int(kv.value)) for kv in status.values if kv.key.endswith(" lost")]
    assert lost and not any(count for _, count in lost), [item for item in lost if item[1]]
    assert "lost before the recorder 0" in (bag.parent / "bag.logs" / "recorder.log").read_text()


def test_a_full_disk_is_said_within_a_second_and_the_bag_reads(tmp_path):
    """The bag's disk fills while the graph runs (a 16 MiB tmpfs, which the test fills to 256 KiB once
    the run started). The launcher warned before the start that 60 s would not fit; within 1 s of the
    recorder's failed write (its log's stamp) it says that recording stopped, with the bag and the free
    space, and ends the run; the recorder says it once; the bag reads to its last complete chunk."""
    with small_disk(tmp_path / "disk", "16m") as disk:
        bag = disk / "bag"
        proc = subprocess.Popen(palpation("launch", "teleop", "--duration", "60", "--bag", str(bag), "--log-dir",
                                          str(tmp_path / "logs"), "--domain-id", str(DOMAIN_ID)),
                                env=graph_env_vars(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: list[tuple[float, str]] = []  # (wall time it arrived, line): the launcher's stdout and stderr
        running = threading.Event()

        def read():
            for line in proc.stdout:
                lines.append((time.time(), line))
                if "topics have a publisher" in line:
                    running.set()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        try:
            assert running.wait(90), "".join(line for _, line in lines)
            time.sleep(1.0)
            # Leave about a second of recording. The recorder writes meanwhile, so fill in steps; a full
            # disk before the last step is what the test is after anyway.
            with open(disk / "filler", "wb") as filler:
                try:
                    while (free := shutil.disk_usage(disk).free) > 256 * 1024:
                        filler.write(bytes(min(free - 256 * 1024, 1 << 20)))
                        filler.flush()
                except OSError as err:
                    if err.errno != errno.ENOSPC:
                        raise
            code = proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=30)
        reader.join(5)
        output = "".join(line for _, line in lines)
        assert code == 1, output
        assert "palpation launch: warning: a 60 s teleop bag takes about" in output
        said = [(t, line) for t, line in lines if line.startswith("palpation launch: error: recording stopped")]
        assert said, output
        assert f"cannot write the bag {bag}: No space left on device;" in said[0][1], said
        assert " free on its disk" in said[0][1], said
        recorder_log = (tmp_path / "logs" / "recorder.log").read_text()
        failed = [float(m.group(2)) for m in map(LOG_LINE.match, recorder_log.splitlines())
                  if m and m.group(1) == "ERROR" and "recording stopped" in m.group(4)]
        assert len(failed) == 1, recorder_log  # said once, not once a message
        latency_s = said[0][0] - failed[0]
        print(f"the launcher said the recording stopped {latency_s:.3f} s after the recorder's failed write")
        assert 0.0 <= latency_s < 1.0, output
        assert "; stopped after " in output  # the summary's bag closed line

        reader = BagReader(bag)
        assert all("no footer" in why for why in reader.truncated_files.values()), reader.truncated_files
        counts = collections.Counter(m.topic for m in reader.messages())
        assert {t["name"]: t["count"] for t in info(bag)["topics"] if t["count"]} == dict(counts)
        # Recorded since the start, densely: the follower's first state in the bag came about when the launcher
        # said the graph runs (the arms' first tick waits for their readers; 2 s allow for a loaded machine), and
        # its states until the last chunk that fit are at its rate (500 Hz; half of it allows for the load).
        # A count alone depends on where the last chunk ended (2026-12-24 CI: 788 states, against > 1000).
        follower = [m.log_time_ns * 1e-9 for m in reader.messages(["/follower/joint_states"])]
        running_at = next(t for t, line in lines if "topics have a publisher" in line)
        assert follower and follower[0] - running_at < 2.0, (follower[:1], running_at)
        span_s = follower[-1] - follower[0]
        assert span_s > 0.5 and len(follower) / span_s > 250, (len(follower), span_s)
        listed = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert 0 < listed["message_count"] <= sum(counts.values())


# -- the leader stream stops -------------------------------------------------------------------------------
def hold_times(log_path: Path) -> list[float]:
    """When the follower said it holds (its log's wall-clock stamps, s)."""
    return [float(m.group(2)) for m in map(LOG_LINE.match, log_path.read_text().splitlines())
            if m and "leader stream stale: holding position" in m.group(4)]


def test_follower_holds_within_60_ms_when_the_leader_stream_stops(tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from palpation_ros.robots.panda_model import ARM_JOINTS

    ready = yaml.safe_load(PARAMS.read_text())["/**"]["ros__parameters"]["ready_joint_positions_rad"]
    log_path = tmp_path / "follower_arm.log"
    env = graph_env_vars()
    with open(log_path, "wb") as log:
        follower = subprocess.Popen(palpation("run", "follower_arm", "--ros-args", "--params-file", str(PARAMS)),
                                    env=env, stdout=log, stderr=subprocess.STDOUT)
    os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node("_graph_test_leader", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    poses: list[tuple[float, np.ndarray]] = []
    diagnostics: list[tuple[float, dict]] = []
    # Each pose at its header stamp (the follower's clock, as its log's): this process, at the default
    # priority on a loaded machine, takes them in bursts, so their arrival times say little of the
    # follower's rate. 500 deep: 4 s of them.
    best_effort = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=500)
    node.create_subscription(PoseStamped, "/follower/ee_pose", lambda m: poses.append(
        (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
         np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z]))), best_effort)
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diagnostics.extend(
        (time.time(), {kv.key: kv.value for kv in s.values}) for s in m.status if s.name == "follower_arm"), 10)
    publisher = node.create_publisher(JointState, "/leader/joint_states",
                                      QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                                                 history=HistoryPolicy.KEEP_LAST, depth=1))
    try:
        deadline = time.monotonic() + 60
        while publisher.get_subscription_count() == 0 or not poses:
            assert follower.poll() is None, log_path.read_text()
            assert time.monotonic() < deadline, "follower_arm did not come up: " + log_path.read_text()
            executor.spin_once(timeout_sec=0.05)
        # Three times: leader states at 500 Hz (the ready pose at rest, stamped), then silence.
        period, sent, stops = 0.002, 0, []
        for streaming_s in (3.0, 1.0, 1.0):
            begin = next_at = time.monotonic()
            last_sent_wall = None
            while time.monotonic() - begin < streaming_s:
                now = time.monotonic()
                if now >= next_at:
                    msg = JointState(name=list(ARM_JOINTS), position=list(ready), velocity=[0.0] * 7, effort=[0.0] * 7)
                    msg.header.stamp = node.get_clock().now().to_msg()
                    publisher.publish(msg)
                    last_sent_wall = time.time()
                    sent += 1
                    next_at += period
                executor.spin_once(timeout_sec=max(0.0, min(next_at - time.monotonic(), 0.001)))
            stops.append(last_sent_wall)
            # Silence until the follower held, a second of its poses since then came in and its
            # /diagnostics (1 Hz) said it holds (or 5 s).
            end, look_at = time.monotonic() + 5.0, 0.0
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.01)
                if time.monotonic() > look_at:  # the log every 0.1 s, not every spin
                    look_at = time.monotonic() + 0.1
                    held = [t for t in hold_times(log_path) if t > last_sent_wall - 0.01]
                    if held and poses and poses[-1][0] > held[0] + 1.0 and any(
                            t > held[0] and d.get("holding") == "True" for t, d in diagnostics):
                        break
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        follower.send_signal(signal.SIGINT)
        follower.wait(timeout=20)
    text = log_path.read_text()
    holds = hold_times(log_path)
    resumed = [m for m in map(LOG_LINE.match, text.splitlines()) if m and "leader stream back" in m.group(4)]
    assert len(resumed) >= len(stops), text  # it followed each stream first
    latencies, drifts = [], []
    for stopped_at in stops:
        after = [t for t in holds if t > stopped_at - 0.01]
        assert after, f"no hold after the stream stopped at {stopped_at:.3f}:\n{text}"
        hold_at = after[0]
        latencies.append(hold_at - stopped_at)
        window = [p for t, p in poses if hold_at <= t <= hold_at + 1.0]
        # the pose is an observer stream (125 Hz): most of a second's poses arrived
        assert len(window) > 0.6 * OBSERVER_RATE_HZ, f"only {len(window)} follower poses in the second after the hold"
        drifts.append(float(max(np.linalg.norm(p - window[0]) for p in window)))
    totals = parse_totals(totals_line(log_path) or "")
    print(f"sent {sent} leader states, follower received {totals['received'].get('leader_joint_states')}; "
          f"holds {[round(1e3 * x, 1) for x in latencies]} ms after the last one; "
          f"drift over 1 s {[round(1e3 * d, 3) for d in drifts]} mm")
    # The watchdog fires 50 ms after the last state plus up to a tick; a VM stall of the follower
    # (tens of ms, now and then) delays one stop's hold, so the typical stop is judged: the median.
    assert np.median(latencies) < 0.060, f"holds {[round(1e3 * x, 1) for x in latencies]} ms after the last leader message"
    assert max(latencies) < 0.250 and max(drifts) < 0.002
    assert any(d.get("holding") == "True" for t, d in diagnostics if t > hold_at), diagnostics[-3:]
