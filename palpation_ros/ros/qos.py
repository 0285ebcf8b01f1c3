"""rclpy QoS profiles of the one table in ``palpation_ros.topics`` (``QOS``)."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from palpation_ros.topics import QOS


def profile(kind: str) -> QoSProfile:
    """The rclpy profile of a QoS class of ``palpation_ros.topics.QOS`` (KeyError naming the classes)."""
    if kind not in QOS:
        raise KeyError(f"unknown QoS class '{kind}'; the classes are: {', '.join(QOS)}")
    policies = QOS[kind]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=policies["depth"],
                      reliability=ReliabilityPolicy[policies["reliability"].upper()],
                      durability=DurabilityPolicy[policies["durability"].upper()])


STATE_QOS = profile("state")
STATE_READER_QOS = profile("state_reader")
COMMAND_QOS = profile("command")
SAMPLES_QOS = profile("samples")
LATCHED_QOS = profile("latched")
