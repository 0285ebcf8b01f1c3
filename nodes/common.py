"""What every palpation_ros node shares: QoS, parameters, the fixed-rate loop, /diagnostics, messages.

- **QoS** as franka_ros2 does it: high-rate state streams best-effort keep-last 1, commands and
  paths reliable, the phantom cloud transient-local (latched).
- **Parameters** are declared from the library's config dataclasses, so the names, defaults and
  validation are the library's; descriptions and ranges come from the node. A run-time change is
  validated by rebuilding the dataclass, then handed to the node.
- **The loop.** Physics nodes tick at a fixed rate on the wall clock and handle incoming messages
  in between (``spin_once`` with the time left until the next tick). A late tick is caught up
  (at most ``max_catch_up_ticks`` at once, ``MAX_CATCH_UP`` by default), so simulated time keeps
  pace with real time; what cannot be caught up is counted as skipped.
- **/diagnostics** at 1 Hz: achieved loop rate and real-time factor (measured, not the target),
  input ages, rates and estimated drops.
"""
from __future__ import annotations

import dataclasses
import math
import os
import signal
import threading
import time
from typing import Callable

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from palpation_ros.geometry import matrix_from_quaternion, quaternion_from_matrix
from palpation_ros.graph.launcher import exit_without_teardown
from palpation_ros.graph.latency import LATENCY_BIN_S, LATENCY_BINS, histogram_percentile_ms, histogram_text
from palpation_ros.robots.panda_model import ARM_JOINTS

STATE_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1)
# Readers of state streams keep 2 s of samples: a polled loop takes them all each tick and uses the
# latest, so none is overwritten unseen when several arrive within one tick or a stall. With 100
# (200 ms at 500 Hz) the follower lost 0.3-0.9 % of the leader's states on a loaded 2-core VM
# (stalls of 337 ms were seen); with 1000, none in two runs of 14 000.
STATE_READER_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1000)
COMMAND_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10)
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
WORLD_FRAME = "world"
SERVICE_PERIOD_S = 0.02  # how often a fixed-rate node lets the executor serve timers and services
SETTLE_S = 0.3
SHUTDOWN = threading.Event()  # set by SIGINT / SIGTERM (see main_for)
MAX_CATCH_UP = 250  # ticks (0.25 s): these VMs stall a process for up to ~150 ms now and then
OK, WARN, ERROR = 0, 1, 2  # DiagnosticStatus levels (the message field is a byte)
DIAGNOSTICS_PERIOD_S = 1.0


# -- parameters ------------------------------------------------------------------------------------
def _ros_value(value):
    return list(value) if isinstance(value, tuple) else value


class ConfigParameters:
    """ROS parameters for one library config dataclass, declared with descriptions and ranges.

    ``ranges`` maps a field to (low, high) for numeric fields; ``on_change`` receives the new, valid
    config when parameters are set at run time (omit it for parameters read only at start).
    """

    def __init__(self, node: Node, cls, descriptions: dict[str, str], ranges: dict[str, tuple] | None = None,
                 on_change: Callable | None = None):
        self.node, self.cls, self.on_change = node, cls, on_change
        self.names = []
        ranges = ranges or {}
        for field in dataclasses.fields(cls):
            descriptor = ParameterDescriptor(description=descriptions.get(field.name, field.name.replace("_", " ")),
                                             read_only=on_change is None)
            if field.name in ranges:
                low, high = ranges[field.name]
                if isinstance(field.default, int) and not isinstance(field.default, bool):
                    descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
                else:
                    descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
            if not node.has_parameter(field.name):
                node.declare_parameter(field.name, _ros_value(field.default), descriptor)
            self.names.append(field.name)
        self.config = self._build({name: node.get_parameter(name).value for name in self.names})
        if on_change is not None:
            node.add_on_set_parameters_callback(self._validate)
            node.add_post_set_parameters_callback(self._apply)

    def _build(self, values: dict):
        return self.cls.from_params(dict(values))

    def _validate(self, parameters) -> SetParametersResult:
        mine = {p.name: p.value for p in parameters if p.name in self.names}
        if not mine:
            return SetParametersResult(successful=True)
        current = {name: self.node.get_parameter(name).value for name in self.names}
        try:
            self._build({**current, **mine})
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply(self, parameters) -> None:
        if any(p.name in self.names for p in parameters):
            self.config = self._build({name: self.node.get_parameter(name).value for name in self.names})
            self.on_change(self.config)


def string_parameter(node: Node, name: str, default: str, description: str) -> str:
    node.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=True))
    return node.get_parameter(name).value


def node_names(text: str) -> list[str]:
    """``"a, b"`` → ``["a", "b"]``: a comma-separated list of node names from a string parameter."""
    return [name.strip() for name in text.split(",") if name.strip()]


# -- monitoring ------------------------------------------------------------------------------------
class InputMonitor:
    """Counts one input stream: receive rate, age of the latest message, latency from its stamp.

    Latency (receive wall time − header stamp, both on this machine's clock) goes into a histogram
    of ``LATENCY_BIN_S`` bins, so its percentiles since start cost nothing to keep.
    """

    def __init__(self, name: str, expected_hz: float):
        self.name, self.expected_hz = name, expected_hz
        self.last_receive_s = None
        self.window_count = 0
        self.total = 0
        self.latency_histogram = [0] * (LATENCY_BINS + 1)  # the last bin collects everything above

    def received(self, stamp_s: float | None = None) -> None:
        now = time.time()
        self.last_receive_s = now
        self.window_count += 1
        self.total += 1
        if stamp_s is not None:
            self.latency_histogram[min(max(int((now - stamp_s) / LATENCY_BIN_S), 0), LATENCY_BINS)] += 1

    def age_s(self, now: float | None = None) -> float:
        """Seconds since the latest message (inf if none yet)."""
        if self.last_receive_s is None:
            return math.inf
        return (time.time() if now is None else now) - self.last_receive_s

    def latency_percentile_ms(self, percent: float) -> float:
        """The latency (ms) below which ``percent`` % of the messages since start arrived; NaN if none."""
        return histogram_percentile_ms(self.latency_histogram, percent)


    def report(self, window_s: float) -> list[KeyValue]:
        rate = self.window_count / window_s
        drop = max(0.0, 1.0 - rate / self.expected_hz) if self.expected_hz > 0 else 0.0
        self.window_count = 0
        return [KeyValue(key=f"{self.name} received", value=str(self.total)),
                KeyValue(key=f"{self.name} rate_hz", value=f"{rate:.1f}"),
                KeyValue(key=f"{self.name} age_ms", value=f"{1e3 * self.age_s():.1f}"),
                KeyValue(key=f"{self.name} rate_shortfall", value=f"{drop:.4f}"),
                KeyValue(key=f"{self.name} latency_p50_ms", value=f"{self.latency_percentile_ms(50):.3f}"),
                KeyValue(key=f"{self.name} latency_p99_ms", value=f"{self.latency_percentile_ms(99):.3f}"),
                KeyValue(key=f"{self.name} latency_histogram", value=histogram_text(self.latency_histogram))]



class CountingPublisher:
    """A publisher that counts what it sent (reported in /diagnostics as ``published <topic>``)."""

    def __init__(self, node: Node, msg_type, topic: str, qos):
        self.topic = topic
        self.publisher = node.create_publisher(msg_type, topic, qos)
        self.count = 0

    def publish(self, msg) -> None:
        self.publisher.publish(msg)
        self.count += 1


def counted_publishers(node: Node) -> list[CountingPublisher]:
    return [value for value in vars(node).values() if isinstance(value, CountingPublisher)]


class Diagnostics:
    """Publishes one DiagnosticStatus for the node on /diagnostics every second, and logs the node's
    totals when it stops (``summary()``)."""

    def __init__(self, node: Node, inputs: list[InputMonitor] | None = None):
        self.node = node
        self.inputs = inputs or []
        self.publisher = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.extra: Callable[[], list[tuple[str, str]]] | None = None
        self.level_check: Callable[[], tuple[int, str]] | None = None  # (OK/WARN/ERROR, message)
        self.loop: FixedRateLoop | None = None
        self._last = time.monotonic()
        node.create_timer(DIAGNOSTICS_PERIOD_S, self.publish)

    def publish(self) -> None:
        now = time.monotonic()
        window = max(now - self._last, 1e-6)
        self._last = now
        status = DiagnosticStatus(name=f"{self.node.get_name()}", hardware_id="palpation_ros")
        values: list[KeyValue] = []
        level, message = OK, "ok"
        if self.loop is not None:
            rate, rtf, skipped, tick_us = self.loop.report(window)
            values += [KeyValue(key="loop_rate_hz", value=f"{rate:.1f}"),
                       KeyValue(key="realtime_factor", value=f"{rtf:.3f}"),
                       KeyValue(key="skipped_ticks", value=str(skipped)),
                       KeyValue(key="tick_us_mean", value=f"{tick_us:.1f}")]
            if rate < 0.95 * self.loop.rate_hz:
                level, message = WARN, f"loop at {rate:.0f} Hz of {self.loop.rate_hz:.0f} Hz"
        for monitor in self.inputs:
            values += monitor.report(window)
        values += [KeyValue(key=f"published {pub.topic}", value=str(pub.count))
                   for pub in counted_publishers(self.node)]
        if self.extra is not None:
            values += [KeyValue(key=k, value=v) for k, v in self.extra()]
        if self.level_check is not None:
            checked = self.level_check()
            if checked[0] > level:
                level, message = checked
        status.level, status.message, status.values = bytes([level]), message, values
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)


    def summary(self) -> str:
        """One log line of totals: messages published per topic and received per input."""
        parts = [f"published {pub.topic}={pub.count}" for pub in counted_publishers(self.node)]
        parts += [f"received {monitor.name}={monitor.total}" for monitor in self.inputs]
        parts += [f"latency {monitor.name} p50={monitor.latency_percentile_ms(50):.3f}ms "
                  f"p99={monitor.latency_percentile_ms(99):.3f}ms" for monitor in self.inputs]
        if self.loop is not None:
            parts.append(f"ticks={self.loop.ticks} skipped={self.loop.skipped}")
        return "totals: " + ", ".join(parts)


def take_waiting(sub: Subscription):
    """Every message waiting on ``sub`` now, as (message, message info) pairs, taken from the
    subscription directly (microseconds each) rather than through an executor (~0.3 ms a spin)."""
    with sub.handle:
        while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
            yield taken


class FixedRateLoop:
    """Calls ``tick()`` at ``rate_hz`` on the wall clock.

    Before each tick it takes every message waiting on the ``poll`` subscriptions and hands it to
    the subscription's callback; every ``SERVICE_PERIOD_S`` it lets the executor serve the rest
    (timers, parameter services, other subscriptions). rclpy's executor costs ~0.3 ms per
    ``spin_once`` here, which at 1 kHz would eat a core on its own; taking from the
    subscriptions directly costs microseconds. (Waking on each message instead, with an rcl wait
    set between ticks, was measured: more CPU, 1.69 against 1.60 cores for the teleop graph, and no
    lower latency, p50 1.1 against 1.0 ms.)
    """

    def __init__(self, node: Node, rate_hz: float, tick: Callable[[], None], poll=(), wait_for=()):
        self.node, self.rate_hz, self.tick, self.poll = node, rate_hz, tick, list(poll)
        self.wait_for = list(wait_for)
        self.nice = node.declare_parameter("loop_nice", 0, ParameterDescriptor(
            description="scheduling nice value of this process's threads, -20..19 (below 0 needs root or "
                        "CAP_SYS_NICE): the haptic loop's nodes and the skin run at -10 so that a busy "
                        "machine serves them first",
            integer_range=[IntegerRange(from_value=-20, to_value=19, step=1)], read_only=True)).value
        self.realtime_priority = node.declare_parameter("loop_realtime_priority", 0, ParameterDescriptor(
            description="SCHED_FIFO priority of this process's threads, 1..98, 0 = the normal scheduler "
                        "(needs root or CAP_SYS_NICE): a woken loop then preempts every normal process "
                        "at once instead of waiting for its time slice",
            integer_range=[IntegerRange(from_value=0, to_value=98, step=1)], read_only=True)).value
        self.max_catch_up = node.declare_parameter("max_catch_up_ticks", MAX_CATCH_UP, ParameterDescriptor(
            description="after a stall, at most this many late ticks are run back to back; the rest of the "
                        "backlog is dropped and counted as skipped (0 = never catch up)",
            integer_range=[IntegerRange(from_value=0, to_value=10000, step=1)], read_only=True)).value
        if self.wait_for:
            self.wait_timeout_s = node.declare_parameter("wait_for_subscribers_s", 5.0, ParameterDescriptor(
                description="before the first tick, wait this long at most for the state topics' subscribers (s)")).value
            self.wait_for_nodes = node_names(string_parameter(
                node, "wait_for_subscriber_nodes", "",
                "comma-separated nodes whose subscriptions to every state topic must be matched before the "
                "first tick (the launcher names the recorder)"))
            self.wait_for_consumers = node_names(string_parameter(
                node, "wait_for_consumer_nodes", "",
                "comma-separated nodes that must have a matched subscription to at least one of the state "
                "topics before the first tick (the teleop scenario names the leader's consumers)"))
        self.period_s = 1.0 / rate_hz
        self.stop_requested = False  # a node may end the loop between ticks (the recorder does)
        self.ticks = 0
        self.skipped = 0
        self.busy_s = 0.0
        self._window_ticks = 0
        self._window_skipped = 0

    def report(self, window_s: float) -> tuple[float, float, int, float]:
        """(achieved rate Hz, real-time factor, ticks skipped, mean tick µs) since the last report."""
        ticks, skipped = self._window_ticks, self._window_skipped
        busy, self.busy_s = self.busy_s, 0.0
        self._window_ticks = self._window_skipped = 0
        return ticks / window_s, ticks * self.period_s / window_s, skipped, 1e6 * busy / max(ticks, 1)

    def take_messages(self) -> int:
        """Hand every waiting message of the polled subscriptions to its callback (with its message
        info, as rclpy's executor does, when the callback takes two arguments); returns how many."""
        taken_count = 0
        for sub in self.poll:
            with_info = sub._callback_type is Subscription.CallbackType.WithMessageInfo
            for taken in take_waiting(sub):
                sub.callback(*taken) if with_info else sub.callback(taken[0])
                taken_count += 1
        return taken_count

    def wait_for_subscribers(self, executor) -> None:
        """Before the first tick: wait until every subscriber the graph knows of on the ``wait_for``
        publishers' topics is matched (steady for ``SETTLE_S``), the ``wait_for_nodes`` among them on
        every topic and each of the ``wait_for_consumers`` on one at least, or ``wait_timeout_s`` has
        passed, so that a recorder or consumer started earlier gets the stream from its first message.

        Naming the consumers matters under load: the graph may know only the recorder when it matches,
        and a follower discovered 0.8 s later missed the start of a demonstration (30 mm behind)."""
        if not self.wait_for:
            return
        deadline = time.monotonic() + self.wait_timeout_s
        steady_since = None
        while time.monotonic() < deadline and not SHUTDOWN.is_set():
            # One graph query per topic: every subscription the graph knows of, with its node's name.
            known = {pub.topic: self.node.get_subscriptions_info_by_topic(pub.topic) for pub in self.wait_for}
            readers = {topic: {info.node_name for info in infos} for topic, infos in known.items()}
            matched = (all(0 < pub.publisher.get_subscription_count() >= len(known[pub.topic])
                           and set(self.wait_for_nodes) <= readers[pub.topic] for pub in self.wait_for)
                       and set(self.wait_for_consumers) <= set().union(*readers.values()))
            steady_since = (steady_since or time.monotonic()) if matched else None
            if steady_since is not None and time.monotonic() - steady_since >= SETTLE_S:
                return
            executor.spin_once(timeout_sec=0.02)
        if not SHUTDOWN.is_set():
            self.node.get_logger().info(f"no subscriber matched on every state topic after {self.wait_timeout_s} s: "
                                        "starting anyway")

    def set_priority(self) -> None:
        """Apply ``loop_nice`` and ``loop_realtime_priority`` to every thread of the process (the DDS
        threads that carry the loop's messages too: Linux schedules each thread on its own, and threads
        started later inherit their creator's policy).

        A real-time loop that cannot keep up would hold its core; the catch-up limit bounds a burst to
        ``max_catch_up_ticks``, and the kernel's real-time throttling (sched_rt_runtime_us, 95 % by
        default) keeps a share for everything else."""
        threads = [int(t) for t in os.listdir("/proc/self/task")]
        if self.nice != 0:
            try:
                for thread in threads:
                    os.setpriority(os.PRIO_PROCESS, thread, self.nice)
            except (OSError, AttributeError) as err:
                self.node.get_logger().warn(f"loop_nice {self.nice} not applied ({err}): running at the default priority")
        if self.realtime_priority > 0:
            try:
                for thread in threads:
                    os.sched_setscheduler(thread, os.SCHED_FIFO, os.sched_param(self.realtime_priority))
            except (OSError, AttributeError) as err:
                self.node.get_logger().warn(f"loop_realtime_priority {self.realtime_priority} not applied ({err}): "
                                            "running under the normal scheduler")

    def run(self, executor) -> None:
        clock = time.monotonic
        service_every = max(1, round(SERVICE_PERIOD_S * self.rate_hz))
        self.set_priority()
        self.wait_for_subscribers(executor)
        next_tick = clock()
        while rclpy.ok() and not self.stop_requested and not SHUTDOWN.is_set():
            now = clock()
            if now < next_tick:
                time.sleep(next_tick - now)
                continue
            behind = int((now - next_tick) / self.period_s)
            if behind > self.max_catch_up:
                # Too far behind to catch up: drop the backlog, and count it.
                self.skipped += behind - self.max_catch_up
                self._window_skipped += behind - self.max_catch_up
                next_tick += (behind - self.max_catch_up) * self.period_s
            start = clock()
            self.take_messages()
            self.tick()
            self.busy_s += clock() - start
            self.ticks += 1
            self._window_ticks += 1
            next_tick += self.period_s
            if self.ticks % service_every == 0:
                executor.spin_once(timeout_sec=0.0)


def spin(node: Node, loop: FixedRateLoop | None = None) -> None:
    """Run a node until SIGINT / SIGTERM or shutdown, then destroy it cleanly.

    Nodes with a ``loop`` run it; the others are served by the executor alone. A stop request is
    seen between ticks or callbacks, never inside one.
    """
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if loop is None:
            while rclpy.ok() and not SHUTDOWN.is_set():
                executor.spin_once(timeout_sec=0.05)
        else:
            loop.run(executor)
    except ExternalShutdownException:
        pass
    finally:
        diagnostics = getattr(node, "diagnostics", None)
        if diagnostics is not None:
            node.get_logger().info(diagnostics.summary())
        close = getattr(node, "close", None)
        if close is not None:
            close()
        executor.remove_node(node)
        node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()


def request_shutdown(signum=None, frame=None) -> None:
    SHUTDOWN.set()


def main_for(node_class, args=None) -> None:
    """The few lines of every node's ``main()``: init, build, spin at the node's rate, shut down.

    SIGINT and SIGTERM only set ``SHUTDOWN`` (rclpy's own handler is off), which the loop checks
    between ticks: the node finishes its tick, logs its totals and closes its resources while the
    context is still alive. (Raising KeyboardInterrupt from the handler instead can land inside
    rclpy's C++ calls and crash the node on its way out.)
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):  # also when started with SIGINT ignored (`cmd &`)
        signal.signal(signum, request_shutdown)
    node = node_class()
    if SHUTDOWN.is_set():  # asked to stop while starting
        node.destroy_node()
        rclpy.try_shutdown()
        return
    spin(node, getattr(node, "loop", None))
    exit_without_teardown()


# -- messages --------------------------------------------------------------------------------------
def stamp_seconds(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def joint_state_msg(node: Node, q: np.ndarray, dq: np.ndarray, effort: np.ndarray) -> JointState:
    msg = JointState(name=list(ARM_JOINTS), position=q.tolist(), velocity=dq.tolist(), effort=effort.tolist())
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


def read_joint_state(msg: JointState) -> tuple[np.ndarray, np.ndarray]:
    """(q, dq) of the seven arm joints in ARM_JOINTS order; ValueError naming what is missing or bad."""
    if list(msg.name) == list(ARM_JOINTS) and len(msg.position) == 7 and len(msg.velocity) == 7:
        q, dq = np.array(msg.position), np.array(msg.velocity)
    else:
        index = {name: i for i, name in enumerate(msg.name)}
        missing = [name for name in ARM_JOINTS if name not in index]
        if missing or len(msg.position) != len(msg.name) or len(msg.velocity) != len(msg.name):
            raise ValueError(f"joint state lacks {missing or 'positions/velocities for every name'}")
        order = [index[name] for name in ARM_JOINTS]
        q, dq = np.array(msg.position)[order], np.array(msg.velocity)[order]
    if not (np.isfinite(q).all() and np.isfinite(dq).all()):
        raise ValueError("joint state contains NaN/Inf")
    return q, dq


def pose_msg(node: Node, position: np.ndarray, rotation: np.ndarray) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = WORLD_FRAME
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position.tolist()
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_matrix(rotation).tolist()
    return msg


def read_pose(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    p, o = msg.pose.position, msg.pose.orientation
    position = np.array([p.x, p.y, p.z])
    if not np.isfinite(position).all():
        raise ValueError("pose position contains NaN/Inf")
    return position, matrix_from_quaternion([o.x, o.y, o.z, o.w])


def wrench_msg(node: Node, wrench: np.ndarray, frame_id: str = WORLD_FRAME) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = frame_id
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in wrench)
    return msg


def read_wrench(msg: WrenchStamped) -> np.ndarray:
    f, t = msg.wrench.force, msg.wrench.torque
    wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
    if not np.isfinite(wrench).all():
        raise ValueError("wrench contains NaN/Inf")
    return wrench


def path_msg(node: Node, frame_id: str, positions_m: np.ndarray, rotations: np.ndarray | None = None,
             period_s: float = 0.05, start_s: float = 0.0) -> Path:
    """nav_msgs/Path of pad poses ``period_s`` apart (the replay contract of nodes/follower_arm.py).

    ``rotations`` None leaves every quaternion zero: "keep the pad's orientation". ``start_s`` is the
    ROS time pose 0 should be reached (0 = as soon as the follower can); pose i is stamped
    start + i × period (from now when start is 0), so the stamps carry the timing.
    """
    msg = Path()
    now = node.get_clock().now().nanoseconds * 1e-9
    msg.header.stamp = _time_msg(start_s)
    msg.header.frame_id = frame_id
    base = start_s or now
    for i, position in enumerate(np.asarray(positions_m, dtype=float)):
        pose = PoseStamped()
        pose.header.stamp = _time_msg(base + i * period_s)
        pose.header.frame_id = frame_id
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in position)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = (quaternion_from_matrix(rotations[i]).tolist() if rotations is not None
                              else (0.0, 0.0, 0.0, 0.0))
        msg.poses.append(pose)
    return msg


def read_path(msg: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(positions (N, 3), quaternions xyzw (N, 4), pose stamps s (N,), header stamp s) of a nav_msgs/Path."""
    positions = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses]).reshape(-1, 3)
    quaternions = np.array([[p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w]
                            for p in msg.poses]).reshape(-1, 4)
    stamps = np.array([stamp_seconds(p.header) for p in msg.poses])
    return positions, quaternions, stamps, stamp_seconds(msg.header)


def _time_msg(seconds: float) -> Time:
    nanoseconds = int(round(seconds * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)
