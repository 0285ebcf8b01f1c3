"""Node shells and the ROS layer in one process over real DDS: parameters, message conversions, the
wall's answers, the fixed-rate loop (and its one private rclpy call), the QoS table."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from palpation_ros.nodes.wall_model import WallModelNode
from palpation_ros.phantoms.phantom import Phantom
from palpation_ros.robots.panda_model import ARM_JOINTS, LEADER_JOINTS, PandaModel
from palpation_ros.ros.diagnostics import CountingPublisher, InputMonitor
from palpation_ros.ros.loop import FixedRateLoop, take_waiting
from palpation_ros.ros.messages import cloud_msg, joint_state_msg, pose_msg, read_joint_state, read_pose, time_msg
from palpation_ros.ros.qos import COMMAND_QOS, LATCHED_QOS, STATE_QOS, STATE_READER_QOS, profile
from palpation_ros.sensors.point_cloud import decode_cloud
from palpation_ros.topics import QOS, TOPICS

from domains import domain_id

STAMP = Time(sec=1, nanosec=0)


@pytest.fixture(scope="module")
def ros():
    os.environ["ROS_DOMAIN_ID"] = str(domain_id(__name__))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    rclpy.init()
    node = rclpy.create_node("test_probe")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_joint_state_reading_reorders_and_rejects(ros):
    q = np.arange(7) * 0.1
    msg = joint_state_msg(STAMP, q, -q, np.zeros(7))
    np.testing.assert_allclose(read_joint_state(msg)[0], q)
    shuffled = JointState(name=list(reversed(ARM_JOINTS)), position=list(reversed(q.tolist())),
                          velocity=[0.0] * 7)
    np.testing.assert_allclose(read_joint_state(shuffled)[0], q)
    with pytest.raises(ValueError, match="lacks"):
        read_joint_state(JointState(name=list(ARM_JOINTS[:6]), position=[0.0] * 6, velocity=[0.0] * 6))
    bad = joint_state_msg(STAMP, q, -q, np.zeros(7))
    bad.position[2] = float("nan")
    with pytest.raises(ValueError, match="NaN/Inf"):
        read_joint_state(bad)


def test_pose_and_cloud_round_trip(ros):
    c, s = np.cos(0.3), np.sin(0.3)
    rotation = np.diag([1.0, -1.0, -1.0]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    position, back = read_pose(pose_msg(STAMP, np.array([0.5, 0.1, 0.2]), rotation))
    np.testing.assert_allclose(back, rotation, atol=1e-12)
    points, normals = Phantom.load("breast_dome").surface_cloud()
    p2, n2 = decode_cloud(cloud_msg(STAMP, points, normals))
    np.testing.assert_allclose(p2, points, atol=1e-6)
    np.testing.assert_allclose(n2, normals, atol=1e-6)


def spin_until(executor, condition, timeout_s=5.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not condition():
        executor.spin_once(timeout_sec=0.01)
    return condition()


def test_wall_node_answers_leader_states_and_validates_parameters(ros):
    """The wall answers each leader joint state with the feedback for the pad pose of those joints
    (pinocchio's forward kinematics in the node), not a pose stream."""
    wall = WallModelNode()
    executor = SingleThreadedExecutor()
    executor.add_node(wall)
    executor.add_node(ros)
    try:
        descriptor = wall.describe_parameter("delta_z_m")
        assert "deformed" in descriptor.description and descriptor.floating_point_range
        phantom = Phantom.load("silicone_block")
        cloud_pub = ros.create_publisher(type(cloud_msg(STAMP, np.zeros((1, 3)), np.zeros((1, 3)))), "/phantom/points",
                                         LATCHED_QOS)
        cloud_pub.publish(cloud_msg(STAMP, *phantom.surface_cloud()))
        assert spin_until(executor, lambda: wall.wall is not None)
        answers = []
        ros.create_subscription(WrenchStamped, "/leader/feedback_wrench", answers.append, COMMAND_QOS)
        state_pub = ros.create_publisher(JointState, "/leader/joint_states", STATE_QOS)
        model = PandaModel()
        below = np.array([0.5, 0.0, phantom.top_z_m - 0.004])  # 4 mm into the wall
        q = model.inverse_kinematics(below, model.tool_pose(model.ready_q)[1], model.ready_q)
        pressing = joint_state_msg(STAMP, q, np.zeros(7), np.zeros(7), LEADER_JOINTS)
        for _ in range(50):
            state_pub.publish(pressing)
            executor.spin_once(timeout_sec=0.01)
        assert spin_until(executor, lambda: len(answers) > 10)
        fz = answers[-1].wrench.force.z
        assert fz == pytest.approx(200 * 0.003 + 5000 * np.expm1(0.001), rel=1e-3)

        rejected = wall.set_parameters([Parameter("k1_n_per_m", value=-5.0)])[0]
        assert not rejected.successful and "k1_n_per_m" in rejected.reason
        accepted = wall.set_parameters([Parameter("k1_n_per_m", value=400.0)])[0]
        assert accepted.successful and wall.wall.config.k1_n_per_m == 400.0
        spin_until(executor, lambda: False, timeout_s=0.3)  # let answers still in flight arrive
        count = len(answers)
        state_pub.publish(pressing)
        assert spin_until(executor, lambda: len(answers) > count)
        assert answers[-1].wrench.force.z == pytest.approx(400 * 0.003 + 5000 * np.expm1(0.001), rel=1e-3)
    finally:
        executor.remove_node(wall)
        wall.destroy_node()


def test_latency_histograms_give_window_percentiles_and_reject_bad_text():
    from palpation_ros.graph.latency import LATENCY_BIN_S, histogram_percentile_ms, histogram_text, parse_histogram

    monitor = InputMonitor("probe", 500.0)
    now = time.time()
    for latency_s in [0.0005] * 96 + [0.010] * 4:  # before the window: 4 % slow
        monitor.received(now - latency_s)
    before = parse_histogram(histogram_text(monitor.latency_histogram))
    for _ in range(100):  # the window: all fast
        monitor.received(time.time() - 0.0005)
    window = parse_histogram(histogram_text(monitor.latency_histogram)) - before
    assert window.sum() == 100
    assert histogram_percentile_ms(window, 99) < 1.0 < monitor.latency_percentile_ms(99)
    assert abs(histogram_percentile_ms(window, 50) - 0.5) <= 2e3 * LATENCY_BIN_S + 0.2
    with pytest.raises(ValueError, match="malformed latency histogram entry 'x:1'"):
        parse_histogram("3:4 x:1")


def test_the_stall_probe_sees_a_process_that_was_stopped():
    """A real stall: the probe's process is stopped (SIGSTOP) for 0.3 s of its 1.5 s busy loop."""
    probe = subprocess.Popen([sys.executable, "-c", "import json; from palpation_ros.graph.latency import "
                              "measure_stalls; print('go', flush=True); print(json.dumps(measure_stalls(1.5)))"],
                             stdout=subprocess.PIPE, text=True)
    assert probe.stdout.readline() == "go\n"
    time.sleep(0.3)  # inside the loop
    probe.send_signal(signal.SIGSTOP)
    time.sleep(0.3)
    probe.send_signal(signal.SIGCONT)
    stalls = json.loads(probe.stdout.readline())
    probe.wait(timeout=30)
    assert stalls["max_ms"] >= 290 and stalls["stalls_over_10ms"] >= 1
    assert 0.29 / 1.5 <= stalls["lost_share"] < 1.0


def test_a_loop_node_runs_its_threads_at_the_priority_asked_for():
    """``loop_realtime_priority`` and ``loop_nice`` reach every thread of a real node process (the
    DDS threads too); the node then stops cleanly on SIGINT."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id(__name__)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    node = subprocess.Popen([sys.executable, "-m", "palpation_ros.nodes.tactile_sensor", "--ros-args",
                             "-p", "tactile_sensor:loop_realtime_priority:=7", "-p", "tactile_sensor:loop_nice:=-3"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline, threads = time.monotonic() + 60, []
        while time.monotonic() < deadline and node.poll() is None:
            threads = [int(t) for t in os.listdir(f"/proc/{node.pid}/task")]
            if os.sched_getscheduler(node.pid) == os.SCHED_FIFO:
                break
            time.sleep(0.2)
        assert os.sched_getscheduler(node.pid) == os.SCHED_FIFO, "the loop never ran under SCHED_FIFO"
        assert len(threads) > 3  # the DDS threads are there
        for thread in threads:
            assert os.sched_getscheduler(thread) == os.SCHED_FIFO, thread
            assert os.sched_getparam(thread).sched_priority == 7 and os.getpriority(os.PRIO_PROCESS, thread) == -3
    finally:
        node.send_signal(signal.SIGINT)
        out, _ = node.communicate(timeout=30)
    assert node.returncode == 0, out
    assert "totals: " in out and "not applied" not in out


def test_a_loop_catches_up_at_most_max_catch_up_ticks_after_a_stall(ros):
    """A 100 ms stall inside a 1 kHz loop: with ``max_catch_up_ticks`` 5 the loop runs 5 late ticks
    and drops the rest of the backlog (counted as skipped); with the default (250) it runs them all."""
    skipped = {}
    for name, overrides in (("strict", [Parameter("max_catch_up_ticks", value=5)]), ("default", [])):
        node = rclpy.create_node(f"catch_up_{name}", parameter_overrides=overrides)
        executor = SingleThreadedExecutor()
        executor.add_node(node)

        def tick():
            if loop.ticks == 10:
                time.sleep(0.1)
            if loop.ticks == 200:
                loop.stop_requested = True

        loop = FixedRateLoop(node, 1000.0, tick)
        try:
            loop.run(executor)
        finally:
            executor.remove_node(node)
            node.destroy_node()
        skipped[name] = loop.skipped
    assert skipped["strict"] >= 90, skipped  # ~95 of the ~100 late ticks
    assert skipped["default"] < skipped["strict"] - 50, skipped


def test_after_a_death_the_launcher_kills_a_node_deaf_to_sigint_within_a_second(tmp_path):
    """A node that ignores SIGINT (here: stopped with SIGSTOP, as one blocked in DDS after a peer was
    SIGKILLed) gets SIGKILL after DIED_STOP_TIMEOUT_S: its SIGTERM would only repeat the request."""
    from palpation_ros.graph import Launcher, NodeSpec, graph_env
    from palpation_ros.graph.launcher import DIED_STOP_TIMEOUT_S

    specs = [NodeSpec(name="skin_a", node="tactile_sensor"), NodeSpec(name="skin_b", node="tactile_sensor")]
    launcher = Launcher(specs, tmp_path / "logs", env=graph_env(domain_id(__name__)), say=lambda _: None)
    launcher.start()
    deaf, other = launcher.nodes
    os.kill(deaf.pid, signal.SIGSTOP)
    time.sleep(0.2)  # let the stop take hold: a SIGINT pending with it is taken first (lower number)
    state = [line for line in open(f"/proc/{deaf.pid}/status") if line.startswith("State")]
    assert "stopped" in state[0], state
    start = time.monotonic()
    codes = launcher.stop(at_once=True)
    took = time.monotonic() - start
    assert deaf.escalated == ["SIGKILL"] and codes["skin_a"] == -signal.SIGKILL, (
        codes, deaf.log_path.read_text()[-2000:])
    assert not other.escalated and not other.alive()
    assert DIED_STOP_TIMEOUT_S <= took < DIED_STOP_TIMEOUT_S + 1.0, took


def test_a_loop_waits_for_the_consumers_it_names_before_its_first_tick(ros):
    """``wait_for_consumer_nodes``: the first tick waits until each named node reads one of the state
    topics, even when the graph already shows another subscriber matched."""
    import threading

    node = rclpy.create_node("consumer_waiter", parameter_overrides=[
        Parameter("wait_for_consumer_nodes", value="late_reader"), Parameter("wait_for_subscribers_s", value=20.0)])
    state, pose = (CountingPublisher(node, JointState, "/waiter/joint_states", STATE_QOS),
                   CountingPublisher(node, PoseStamped, "/waiter/ee_pose", STATE_QOS))
    loop = FixedRateLoop(node, 1000.0, lambda: None, wait_for=[state, pose])
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    done = threading.Event()
    waiter = threading.Thread(target=lambda: (loop.wait_for_subscribers(executor), done.set()), daemon=True)
    readers = []
    try:
        early = rclpy.create_node("early_reader")
        readers.append(early)
        early.create_subscription(JointState, "/waiter/joint_states", lambda _: None, STATE_READER_QOS)
        early.create_subscription(PoseStamped, "/waiter/ee_pose", lambda _: None, STATE_READER_QOS)
        waiter.start()
        assert not done.wait(1.5), "started with only the early reader matched"
        late = rclpy.create_node("late_reader")
        readers.append(late)
        named_at = time.monotonic()
        late.create_subscription(PoseStamped, "/waiter/ee_pose", lambda _: None, STATE_READER_QOS)
        assert done.wait(10.0), "never started once the named consumer read a state topic"
        assert time.monotonic() - named_at >= 0.25  # steady for SETTLE_S first
    finally:
        done.wait(25.0)
        executor.remove_node(node)
        for reader in readers + [node]:
            reader.destroy_node()


def test_take_waiting_still_takes_messages_with_their_info(ros):
    """rclpy's subscription handle still has ``take_message(type, raw)`` returning (message, info)
    with the DDS source timestamp, and None once empty: if a release changes it, this fails."""
    publisher = ros.create_publisher(JointState, "/probe/joint_states", STATE_QOS)
    subscription = ros.create_subscription(JointState, "/probe/joint_states", lambda _: None, STATE_READER_QOS)
    deadline = time.monotonic() + 10
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    q = np.linspace(0.1, 0.7, 7)
    sent_ns = time.time_ns()
    for k in range(5):
        publisher.publish(joint_state_msg(time_msg(k + 1.0), q + k, -q, q))
    taken = []
    while len(taken) < 5 and time.monotonic() < deadline:
        taken += list(take_waiting(subscription))
        time.sleep(0.01)
    assert len(taken) == 5
    for k, (message, info) in enumerate(taken):
        np.testing.assert_allclose(read_joint_state(message)[0], q + k)
        assert message.header.stamp.sec == k + 1
        assert abs(info["source_timestamp"] - sent_ns) < 5e9
    assert list(take_waiting(subscription)) == []


def test_the_loop_hands_polled_messages_to_their_callbacks_before_each_tick(ros):
    publisher = ros.create_publisher(JointState, "/probe/polled", STATE_QOS)
    received, infos, ticks_at_receive = [], [], []
    plain = ros.create_subscription(JointState, "/probe/polled", received.append, STATE_READER_QOS)
    with_info = ros.create_subscription(JointState, "/probe/polled", lambda m, info: infos.append(info),
                                         STATE_READER_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(ros)

    def tick():
        ticks_at_receive.append(len(received))
        if loop.ticks == 20:
            publisher.publish(joint_state_msg(time_msg(1.0), *[np.zeros(7)] * 3))
        if len(received) and loop.ticks > 40:
            loop.stop_requested = True

    loop = FixedRateLoop(ros, 200.0, tick, poll=[plain, with_info])
    deadline = time.monotonic() + 10
    while publisher.get_subscription_count() < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    loop.run(executor)
    executor.remove_node(ros)
    assert len(received) == 1 and len(infos) == 1 and "source_timestamp" in infos[0]


def test_every_topic_has_a_qos_class_of_the_one_table():
    for topic, (_, kind) in TOPICS.items():
        assert kind in QOS, topic
        assert profile(kind).depth == QOS[kind]["depth"]
    with pytest.raises(KeyError, match="unknown QoS class 'fast'"):
        profile("fast")
