"""The recorder and bag_player nodes as real processes over DDS (rmw_fastrtps, localhost only).

The test process publishes sensor_msgs/JointState at 500 Hz (best effort) and std_msgs/String at
50 Hz (reliable) from an rclpy node, and subscribes to what the player replays.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from palpation_ros.bags import BagReader, info

from domains import domain_id

# One DDS domain for this module, away from other tests' traffic (0 is the default; avoid it).
DOMAIN_ID = domain_id(__name__)
JS_TOPIC, NOTE_TOPIC = "/bagtest/joint_states", "/bagtest/note"
# The SIGKILL test has topics of its own: a killed recorder's readers stay in the DDS graph until
# their lease runs out, and a reliable writer still matched to one delivers late to everyone.
KILL_TOPICS = ("/bagtest_killed/joint_states", "/bagtest_killed/note")
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
STARTUP_TIMEOUT_S = 20.0


@dataclass
class Received:
    times: dict[str, list[float]] = field(default_factory=lambda: {JS_TOPIC: [], NOTE_TOPIC: []})
    diagnostics: list = field(default_factory=list)


class Graph:
    """An rclpy node in the test process, spun in a background thread."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("bag_test", context=self.context)
        self.pubs = {}
        self.publishers((JS_TOPIC, NOTE_TOPIC))
        self.received = Received()
        self.lock = threading.Lock()
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:
            pass

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == "recorder":
                with self.lock:
                    self.received.diagnostics.append({kv.key: kv.value for kv in status.values})

    def subscribe_counts(self):
        """Raw subscriptions to both topics that log when each message was sent (QoS matching the player's offer).

        The DDS source timestamp (the publisher's clock at publish, same machine) times the player,
        not this process's executor, which a loaded machine may run late and in bursts."""
        for topic, msg_type, qos in ((JS_TOPIC, JointState, QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)),
                                     (NOTE_TOPIC, String, QoSProfile(depth=1000))):
            def callback(_data, info, topic=topic):
                with self.lock:
                    self.received.times[topic].append(info["source_timestamp"] * 1e-9)
            self.node.create_subscription(msg_type, topic, callback, qos, raw=True)

    def publishers(self, topics):
        """(JointState best-effort, String reliable) publishers for a (joint states, note) topic pair."""
        if topics not in self.pubs:
            self.pubs[topics] = (
                self.node.create_publisher(JointState, topics[0],
                                           QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)),
                self.node.create_publisher(String, topics[1], QoSProfile(depth=100)))
        return self.pubs[topics]

    def subscriber_gids(self, topics) -> set:
        return {bytes(e.endpoint_gid) for topic in topics for e in self.node.get_subscriptions_info_by_topic(topic)}

    def wait_for_recorder(self, proc, known: set, topics, timeout=STARTUP_TIMEOUT_S):
        """Wait until this recorder (a subscriber not in ``known``: a SIGKILLed one stays in the DDS
        graph until its lease ends) subscribes to both topics."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            fresh = [topic for topic in topics
                     if any(e.node_name == "recorder" and bytes(e.endpoint_gid) not in known
                            for e in self.node.get_subscriptions_info_by_topic(topic))]
            if len(fresh) == 2 and all(pub.get_subscription_count() >= self.node.count_subscribers(pub.topic_name)
                                       for pub in self.publishers(topics)):
                return  # and this process's publishers have matched every reader of their topics, the new ones too
            assert proc.poll() is None, f"recorder exited early:\n{proc.stderr.read()}"
            time.sleep(0.05)
        raise AssertionError("the recorder did not subscribe to the test topics in time")

    def publish(self, duration_s: float, rate_hz: float = 500.0, note_every: int = 10, tag: str = "",
                topics=(JS_TOPIC, NOTE_TOPIC)) -> dict:
        """JointState at rate_hz, a String every note_every-th tick; returns the counts and the notes."""
        js_topic, note_topic = topics
        js_pub, note_pub = self.publishers(topics)
        counts = {js_topic: 0, note_topic: 0}
        notes = []
        period = 1.0 / rate_hz
        start = next_t = time.monotonic()
        i = 0
        while time.monotonic() - start < duration_s:
            msg = JointState(name=JOINTS, position=[i * 1e-3] * 7, velocity=[0.1] * 7, effort=[0.0] * 7)
            msg.header.stamp = self.node.get_clock().now().to_msg()
            js_pub.publish(msg)
            counts[js_topic] += 1
            if i % note_every == 0:
                text = f"{tag}{i}"
                note_pub.publish(String(data=text))
                notes.append(text)
                counts[note_topic] += 1
            i += 1
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        return {"counts": counts, "notes": notes}

    def call(self, service: str, timeout=10.0) -> Trigger.Response:
        client = self.node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=timeout), f"{service} not available"
        future = client.call_async(Trigger.Request())
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert future.done(), f"{service} did not answer"
        self.node.destroy_client(client)
        return future.result()

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def env():
    names = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY")
    saved = {k: os.environ.get(k) for k in names}
    os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    yield dict(os.environ)
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="module")
def graph(env):
    g = Graph()
    yield g
    g.close()


STARTED: list[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def no_leftover_processes():
    """Whatever a test started is gone when it ends, failed or not."""
    yield
    while STARTED:
        proc = STARTED.pop()
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)


def start_node(module: str, env: dict, *params: str) -> subprocess.Popen:
    args = [sys.executable, "-m", f"palpation_ros.nodes.{module}", "--ros-args"]
    for p in params:
        args += ["-p", p]
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    STARTED.append(proc)
    return proc


def start_recorder(graph, env, output: Path, *params: str, topics=(JS_TOPIC, NOTE_TOPIC)) -> subprocess.Popen:
    """Start a recorder on the test topics and wait until it has subscribed to both."""
    graph.publishers(topics)  # the recorder only subscribes to topics that have a publisher
    known = graph.subscriber_gids(topics)
    proc = start_node("recorder", env, f"output:={output}", "discovery_period_s:=0.2",
                      f"topics:=['{topics[0]}','{topics[1]}']", *params)
    try:
        graph.wait_for_recorder(proc, known, topics)
    except AssertionError as err:
        proc.kill()
        _out, log = proc.communicate(timeout=10)
        seen = {t: [(e.node_name, bytes(e.endpoint_gid) in known) for e in graph.node.get_subscriptions_info_by_topic(t)]
                for t in topics}
        raise AssertionError(f"{err}; subscribers seen (node, known before): {seen}; recorder log:\n{log}") from None
    return proc


def stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout=15.0) -> tuple[int, str]:
    proc.send_signal(sig)
    try:
        _out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _out, err = proc.communicate()
        raise AssertionError(f"process did not stop within {timeout} s:\n{err}")
    return proc.returncode, err


def bag_counts(bag: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for m in BagReader(bag).messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


@pytest.fixture(scope="module")
def recorded(graph, env, tmp_path_factory):
    """A 3 s recording stopped with SIGINT: (bag, published counts, recorder stderr, return code)."""
    bag = tmp_path_factory.mktemp("rec") / "teleop"
    proc = start_recorder(graph, env, bag, "compression:=zstd")
    published = graph.publish(3.0)
    time.sleep(0.3)
    rc, err = stop(proc)
    return bag, published, err, rc


def test_sigint_keeps_what_was_received(recorded):
    bag, published, err, rc = recorded
    assert rc == 0, err
    counts = bag_counts(bag)
    for topic, n in published["counts"].items():
        assert n > 0
        assert counts.get(topic, 0) >= 0.99 * n, f"{topic}: {counts.get(topic, 0)} of {n} recorded\n{err}"
        assert counts.get(topic, 0) <= n
    print(f"SIGINT: published {published['counts']}, recorded {counts}")
    assert published["counts"][JS_TOPIC] >= 1300  # 500 Hz for 3 s, on a loaded machine
    # reliable topic: every message, in order, decodable
    reader = BagReader(bag)
    notes = [m.decoded.data for m in reader.messages(topics=[NOTE_TOPIC], decode=True)]
    assert notes == published["notes"]
    states = [m.decoded for m in reader.messages(topics=[JS_TOPIC], decode=True)]
    assert list(states[0].name) == JOINTS and len(states[-1].position) == 7
    # offered QoS of the publishers is in the bag; final metadata.yaml has the full counts
    topics = reader.topics()
    assert topics[JS_TOPIC].offered_qos_profiles[0]["reliability"] == "best_effort"
    assert topics[NOTE_TOPIC].offered_qos_profiles[0]["reliability"] == "reliable"
    m = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in m["topics_with_message_count"]} == counts
    assert f"{JS_TOPIC}: received {counts[JS_TOPIC]}, written {counts[JS_TOPIC]}" in err
    # a second rosbag2 implementation decodes it too
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        decoded = [r.deserialize(raw, c.msgtype) for c, _t, raw in r.messages()]
    assert len(decoded) == sum(counts.values())
    # recorded at 500 Hz: receive-time rate from the bag
    rates = {t["name"]: t["rate_hz"] for t in info(bag)["topics"]}
    assert rates[JS_TOPIC] == pytest.approx(500.0, rel=0.1)


def test_pause_and_resume(graph, env, tmp_path):
    bag = tmp_path / "paused"
    proc = start_recorder(graph, env, bag)
    with graph.lock:
        graph.received.diagnostics.clear()
    before = graph.publish(1.0, rate_hz=100.0, note_every=1, tag="a")
    time.sleep(0.3)  # what is in flight lands before the pause
    response = graph.call("/recorder/pause")
    assert response.success and response.message == "paused"
    assert graph.call("/recorder/is_paused").success
    during = graph.publish(1.0, rate_hz=100.0, note_every=1, tag="p")
    time.sleep(0.3)
    assert graph.call("/recorder/resume").success
    assert not graph.call("/recorder/is_paused").success
    after = graph.publish(1.5, rate_hz=100.0, note_every=1, tag="c")
    time.sleep(0.2)
    with graph.lock:
        diagnostics = list(graph.received.diagnostics)
    rc, err = stop(proc)
    assert rc == 0, err
    notes = [m.decoded.data for m in BagReader(bag).messages(topics=[NOTE_TOPIC], decode=True)]
    assert not [n for n in notes if n.startswith("p")], "messages published while paused were written"
    assert notes == before["notes"] + after["notes"]  # reliable: all of the rest, in order
    paused_n = during["counts"][NOTE_TOPIC]
    print(f"pause: written {len(notes)} of {len(before['notes']) + len(after['notes'])}, paused {paused_n}")
    assert f"{NOTE_TOPIC}: received {len(notes) + paused_n}, written {len(notes)}, dropped while paused {paused_n}" in err
    # /diagnostics reported the paused drops while still running
    assert diagnostics, "no recorder diagnostics received"
    last = diagnostics[-1]
    assert int(last[f"{NOTE_TOPIC} paused_dropped"]) == paused_n
    assert int(last[f"{NOTE_TOPIC} written"]) >= len(before["notes"])
    assert float(last[f"{JS_TOPIC} rate_hz"]) > 50.0


def play(graph, env, bag: Path, *params: str) -> tuple[dict[str, list[float]], str, object]:
    with graph.lock:
        for times in graph.received.times.values():
            times.clear()
    proc = start_node("bag_player", env, f"bag:={bag}", "wait_for_subscribers_s:=15.0", *params)
    publisher_qos = None
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while publisher_qos is None and time.monotonic() < deadline and proc.poll() is None:
        for endpoint in graph.node.get_publishers_info_by_topic(JS_TOPIC):
            if endpoint.node_name == "bag_player":
                publisher_qos = endpoint.qos_profile
        time.sleep(0.02)
    try:
        _out, err = proc.communicate(timeout=40)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 0, err
    time.sleep(0.3)
    with graph.lock:
        times = {t: list(v) for t, v in graph.received.times.items()}
    return times, err, publisher_qos


def spans(bag: Path, topics: list[str] | None = None) -> tuple[float, dict[str, int]]:
    """(first to last recorded message of ``topics`` (all: None) in s, message count per topic)."""
    reader = BagReader(bag)
    stamps = [m.log_time_ns for m in reader.messages(topics=topics)]
    counts = bag_counts(bag)
    return (max(stamps) - min(stamps)) / 1e9, counts


@pytest.fixture(scope="module")
def subscribed(graph):
    graph.subscribe_counts()
    return graph


def received(times, counts, topic, err) -> None:
    """The reliable topic arrives whole; the best-effort one (as recorded, 1–2 kHz) may lose a message
    or two to a loaded machine, as best effort allows."""
    got, sent = len(times[topic]), counts[topic]
    if topic == NOTE_TOPIC:
        assert got == sent, f"{topic}: {got} received of {sent}\n{err}"
    else:
        assert sent - 0.002 * sent <= got <= sent, f"{topic}: {got} received of {sent}\n{err}"


def test_player_reproduces_counts_and_timing(subscribed, env, recorded):
    bag = recorded[0]
    recorded_span, counts = spans(bag)
    times, err, qos = play(subscribed, env, bag, "progress:=true")
    assert qos is not None and qos.reliability == ReliabilityPolicy.BEST_EFFORT  # the recorded offer
    for topic in (JS_TOPIC, NOTE_TOPIC):
        assert f"{topic}: published {counts[topic]}" in err  # the player sent every recorded message
        received(times, counts, topic, err)
    all_times = times[JS_TOPIC] + times[NOTE_TOPIC]
    replay_span = max(all_times) - min(all_times)
    print(f"replay x1: received {[len(times[t]) for t in (JS_TOPIC, NOTE_TOPIC)]} of {counts}, "
          f"span {replay_span:.4f} s vs recorded {recorded_span:.4f} s")
    assert replay_span == pytest.approx(recorded_span, rel=0.05)
    assert "msg" in err  # the tqdm bar went to stderr


def test_player_rate_and_filter(subscribed, env, recorded):
    bag = recorded[0]
    recorded_span, counts = spans(bag, [JS_TOPIC])
    times, err, _ = play(subscribed, env, bag, "rate:=2.0", f"topics:=['{JS_TOPIC}']")
    assert len(times[NOTE_TOPIC]) == 0  # filtered out
    received(times, counts, JS_TOPIC, err)
    replay_span = max(times[JS_TOPIC]) - min(times[JS_TOPIC])
    print(f"replay x2: received {len(times[JS_TOPIC])} of {counts[JS_TOPIC]}, span {replay_span:.4f} s "
          f"vs recorded {recorded_span:.4f} s")
    assert replay_span == pytest.approx(recorded_span / 2.0, rel=0.10)


def test_sigkill_leaves_a_readable_bag(graph, env, tmp_path):
    # last in the module (see KILL_TOPICS)
    js_topic, note_topic = KILL_TOPICS
    bag = tmp_path / "killed"
    proc = start_recorder(graph, env, bag, "chunk_size_bytes:=4096", "compression:=lz4", topics=KILL_TOPICS)
    published = graph.publish(2.0, topics=KILL_TOPICS)

    def listed_states() -> int:
        """The joint states metadata.yaml counts on disk (the recorder refreshes it each diagnostics period)."""
        try:
            m = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        except (OSError, TypeError, KeyError, yaml.YAMLError):  # not written yet, or being replaced
            return 0
        return sum(t["message_count"] for t in m["topics_with_message_count"] if t["topic_metadata"]["name"] == js_topic)

    deadline = time.monotonic() + 5.0
    while listed_states() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.kill()
    proc.communicate(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    m = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert m["relative_file_paths"] == ["killed_0.mcap"]
    assert {t["topic_metadata"]["name"] for t in m["topics_with_message_count"]} == set(KILL_TOPICS)
    reader = BagReader(bag)
    assert list(reader.truncated_files) == [str(bag / "killed_0.mcap")]
    counts = bag_counts(bag)
    n = published["counts"][js_topic]
    # everything but the last, unfinished 4 KiB chunk (~12 joint states) is there
    assert counts[js_topic] >= n - 40, (counts, published["counts"])
    print(f"SIGKILL: published {published['counts']}, readable {counts}")
    listed = {t["topic_metadata"]["name"]: t["message_count"] for t in m["topics_with_message_count"]}
    assert 0 < listed[js_topic] <= counts[js_topic]  # metadata.yaml never claims more than is on disk
    states = [x.decoded for x in reader.messages(topics=[js_topic], decode=True)]
    assert len(states) == counts[js_topic] and list(states[-1].name) == JOINTS
    assert info(bag)["truncated"] is True
