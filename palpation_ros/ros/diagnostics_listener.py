"""/diagnostics as it arrives, kept by status: what ``palpation bench graph`` reads the running graph's figures from."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray

from palpation_ros.graph.diagnostics import status_values
from palpation_ros.ros.tool_node import ToolNode


class DiagnosticsListener(ToolNode):
    """``samples[status name]``: (header stamp in s, {key: value}) of each status heard, in order."""

    def __init__(self, name: str):
        super().__init__(name)
        self.samples: dict[str, list[tuple[float, dict[str, str]]]] = {}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._receive, 100)
        self.executor.add_node(self.node)

    def _receive(self, msg: DiagnosticArray) -> None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        for status in msg.status:
            self.samples.setdefault(status.name, []).append((stamp, status_values(status)))

    def spin(self, seconds: float) -> None:
        """Take what arrives for up to ``seconds``."""
        self.executor.spin_once(timeout_sec=seconds)
