"""A node of a tool (the launcher, a bench), not of the graph: a hidden rclpy node in its own context.

Its own context, without rclpy's signal handlers (the tool handles SIGINT itself), without rosout
and without parameter services: the graph's nodes and ``ros2 node list`` hardly see it.
"""
from __future__ import annotations

import rclpy
import rclpy.executors
from rclpy.signals import SignalHandlerOptions

TOOL_NODE = "_palpation_launch"  # the hidden nodes' name prefix (a leading _ hides a node from ros2 node list)


class ToolNode:
    """``node`` in a context of its own, with a SingleThreadedExecutor to serve it."""

    def __init__(self, name: str):
        self.name = name
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context, start_parameter_services=False,
                                      enable_rosout=False)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
