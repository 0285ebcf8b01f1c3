"""The follower's /follower/path_status as a node that sends it paths follows it (the explorer, the examiner).

``PathStatusWatch.expect(stamp)`` names the path just sent (its header stamp); ``status`` is then
that path's state as ``control.path_tracking.path_status`` reads it from the follower's messages
(empty until the follower says something of it), its execution's start kept from the first
executing status.
"""
from __future__ import annotations

from rclpy.node import Node
from std_msgs.msg import String

from palpation_ros.control.path_tracking import path_status
from palpation_ros.ros.qos import LATCHED_QOS


class PathStatusWatch:
    def __init__(self, node: Node):
        self.node = node
        self.path_stamp_s: float | None = None
        self.status: dict = {}
        node.create_subscription(String, "/follower/path_status", self._receive, LATCHED_QOS)

    def expect(self, path_stamp_s: float) -> None:
        """A new path was sent, stamped ``path_stamp_s``: its status starts empty."""
        self.path_stamp_s, self.status = path_stamp_s, {}

    def _receive(self, msg: String) -> None:
        if self.path_stamp_s is None:
            return
        try:
            status = path_status(msg.data, self.path_stamp_s, self.status)
        except ValueError:
            self.node.get_logger().warn(f"unreadable path status {msg.data!r}", throttle_duration_sec=1.0)
            return
        if status is not None:
            self.status = status
