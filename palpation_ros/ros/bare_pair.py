"""The floor of the leader -> follower latency on this machine: the same stream between two bare rclpy processes."""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
from sensor_msgs.msg import JointState

from palpation_ros.ros.loop import take_waiting
from palpation_ros.ros.messages import stamp_seconds
from palpation_ros.ros.qos import STATE_READER_QOS
from palpation_ros.ros.tool_node import ToolNode

BARE_PAIR_TOPIC = "/bench/bare_joint_states"


def bare_pair_latency(seconds: float) -> dict:
    """Latency (ms) of the leader's state stream between two bare rclpy processes: ``publish_states``
    (``ros/message_costs.py``) in a child and here a 1 kHz sleep loop that takes its messages as the follower's loop does
    (``ros/loop.py``: from the subscription, before each tick). Whatever this shows is the machine's
    and DDS's, not the graph's. The first second (discovery) is left out."""
    reader = ToolNode("bench_bare_reader")
    subscription = reader.node.create_subscription(JointState, BARE_PAIR_TOPIC, lambda _: None, STATE_READER_QOS)
    writer = subprocess.Popen([sys.executable, "-c", "from palpation_ros.ros.message_costs import publish_states; "
                               f"publish_states({BARE_PAIR_TOPIC!r}, {seconds + 1.0})"])
    latencies, first_s = [], None
    next_s = time.monotonic()
    try:
        while writer.poll() is None:
            next_s += 1e-3
            time.sleep(max(0.0, next_s - time.monotonic()))
            for msg, _ in take_waiting(subscription):
                stamp = stamp_seconds(msg.header)
                first_s = first_s or stamp
                if stamp - first_s > 1.0:
                    latencies.append(time.time() - stamp)
    finally:
        reader.close()
    if writer.returncode != 0 or not latencies:
        raise RuntimeError(f"the bare rclpy pair did not run (writer exit code {writer.returncode}, "
                           f"{len(latencies)} messages)")
    ms = 1e3 * np.array(latencies)
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
            "over_2ms_share": float(np.mean(ms > 2.0)), "messages": len(ms)}
