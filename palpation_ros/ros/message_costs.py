"""``palpation bench messages``: what one message costs on this machine, by the ways a node can take it.

Each figure is the CPU (share of one core) of one process over ``seconds``, measured with the
leader's state message (sensor_msgs/JointState, 7 joints) and QoS at 500 Hz between processes of
this machine, as in the teleop graph:

- ``loop_1khz``: a 1 kHz sleep loop that does nothing else (what every physics node pays to tick);
- ``publish_1_reader`` / ``publish_3_readers``: a writer publishing from a 500 Hz sleep loop, with 1
  or 3 readers;
- ``receive_*``: a reader of the stream, by the way it takes its messages: rclpy's EventsExecutor
  woken per message (``events``); a 1 kHz loop taking them from the subscription directly
  (``loop_take``, the fixed-rate loop's way, ``ros/loop.py``); a 1 kHz loop draining the
  EventsExecutor (``loop_events_drain``, its public ``spin_until_future_complete`` with a zero
  timeout); a 1 kHz loop calling the SingleThreadedExecutor's ``spin_once(0)`` (``loop_spin_once``).

A reader's figure includes its own loop; the difference to ``loop_1khz`` is what its messages cost.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

TOPIC = "/bench/message_costs"
RATE_HZ = 500.0
RECEIVE_WAYS = ("events", "loop_take", "loop_events_drain", "loop_spin_once")


def publish_states(topic: str, seconds: float, readers: int = 1, rate_hz: float = RATE_HZ) -> float:
    """The leader's state message and QoS at ``rate_hz`` from a sleep loop, stamped just before each
    publish, for ``seconds`` once ``readers`` readers are matched; returns the CPU share of one core
    while publishing. (Also the writer of ``palpation bench graph``'s bare rclpy pair.)"""
    import numpy as np
    import rclpy
    from sensor_msgs.msg import JointState

    from palpation_ros.ros.messages import joint_state_msg
    from palpation_ros.ros.qos import STATE_QOS

    rclpy.init()
    node = rclpy.create_node(f"state_writer_{os.getpid()}")
    publisher = node.create_publisher(JointState, topic, STATE_QOS)
    deadline = time.monotonic() + 30.0
    while publisher.get_subscription_count() < readers and time.monotonic() < deadline:
        time.sleep(0.01)
    zeros = np.zeros(7)
    start, cpu_start = time.monotonic(), time.process_time()
    next_s = start
    while next_s < start + seconds:
        next_s += 1.0 / rate_hz
        time.sleep(max(0.0, next_s - time.monotonic()))
        publisher.publish(joint_state_msg(node.get_clock().now().to_msg(), zeros, zeros, zeros))
    cpu = (time.process_time() - cpu_start) / (time.monotonic() - start)
    node.destroy_node()
    rclpy.shutdown()
    return cpu


def _child(role: str, way: str, seconds: float) -> None:
    """One measured process: ``writer`` (``way`` = how many readers to wait for), ``reader`` (``way``:
    one of RECEIVE_WAYS) or ``loop`` (the bare 1 kHz loop); prints its CPU share as JSON."""
    from palpation_ros.process_exit import exit_without_teardown

    if role == "writer":
        print(json.dumps({"cpu_share": publish_states(TOPIC, seconds, int(way)), "received": 0}), flush=True)
        exit_without_teardown()

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    from palpation_ros.ros.loop import take_waiting
    from palpation_ros.ros.qos import STATE_READER_QOS

    rclpy.init()
    node = rclpy.create_node(f"message_costs_{role}_{os.getpid()}")
    received = [0]
    if role == "reader":
        subscription = node.create_subscription(JointState, TOPIC, lambda _: received.__setitem__(0, received[0] + 1),
                                                STATE_READER_QOS)
    executor = EventsExecutor() if way in ("events", "loop_events_drain") else SingleThreadedExecutor()
    executor.add_node(node)
    never = Future()

    def step() -> None:
        if way == "events":
            executor.spin_once(timeout_sec=0.1)
            return
        nonlocal next_s
        next_s += 1e-3
        time.sleep(max(0.0, next_s - time.monotonic()))
        if way == "loop_take":
            for message, _ in take_waiting(subscription):
                subscription.callback(message)
        elif way == "loop_events_drain":
            executor.spin_until_future_complete(never, timeout_sec=0.0)
        elif way == "loop_spin_once":
            executor.spin_once(timeout_sec=0.0)

    next_s = time.monotonic()
    deadline = next_s + 30.0
    while role == "reader" and received[0] == 0 and time.monotonic() < deadline:  # the stream has started
        step()
    start, cpu_start = time.monotonic(), time.process_time()
    next_s = start
    while time.monotonic() - start < seconds:
        step()
    cpu = (time.process_time() - cpu_start) / (time.monotonic() - start)
    print(json.dumps({"cpu_share": cpu, "received": received[0]}), flush=True)
    exit_without_teardown()


def _spawn(role: str, way: str, seconds: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "from palpation_ros.ros.message_costs import _child; "
                             f"_child({role!r}, {way!r}, {seconds})"], stdout=subprocess.PIPE, text=True)


def _result(process: subprocess.Popen) -> dict:
    out, _ = process.communicate(timeout=120)
    if process.returncode != 0:
        raise RuntimeError(f"a message-cost process failed (exit code {process.returncode})")
    return json.loads(out.strip().splitlines()[-1])


def bench_messages(seconds: float = 8.0, progress=None) -> dict:
    """Every figure of the module's text, each from its own processes, one after another."""
    runs = [("loop_1khz", [("loop", "none")], None), ("publish_1_reader", [("reader", "events")], "1"),
            ("publish_3_readers", [("reader", "events")] * 3, "3")]
    runs += [(f"receive_{way}", [("reader", way)], "1") for way in RECEIVE_WAYS]
    result = {}
    for name, readers, writer in runs:
        children = [_spawn(role, way, seconds) for role, way in readers]
        sender = _spawn("writer", writer, seconds + 8.0) if writer else None
        readings = [_result(child) for child in children]
        sent = _result(sender) if sender else None
        if name.startswith("publish"):
            result[name] = sent["cpu_share"]
        else:
            result[name] = readings[0]["cpu_share"]
            if writer and readings[0]["received"] == 0:
                raise RuntimeError(f"{name}: the reader received nothing")
        if progress is not None:
            progress(name)
    result["seconds"] = seconds
    result["rate_hz"] = RATE_HZ
    # Per message, µs of CPU: what reading adds to the bare loop (the EventsExecutor has no loop), and
    # a publish (the writer's own 500 Hz sleep included).
    result["receive_us_per_message"] = {
        way: 1e6 * (result[f"receive_{way}"] - (result["loop_1khz"] if way != "events" else 0.0)) / RATE_HZ
        for way in RECEIVE_WAYS}
    result["publish_us_per_message"] = {readers: 1e6 * result[f"publish_{readers}"] / RATE_HZ
                                        for readers in ("1_reader", "3_readers")}
    return result
