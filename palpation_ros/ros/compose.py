"""Several nodes in one process: ``python -m palpation_ros.ros.compose <node> <node> ... --ros-args ...``.

What a ROS 2 component container is for C++ nodes, for this project's nodes: each named module of
``palpation_ros.nodes`` contributes its node class, the nodes are built in the order given (answerers
before the nodes whose streams they answer) and ``ros/process.spin`` runs them in one thread.

Why: on these VMs a message to another process costs its publisher 50-100 µs of waking that process
(the shared-memory transport's semaphore, ``palpation bench graph``; docs/performance.md), and a node
that answers a 500 Hz stream pays as much again to be woken. Between nodes of one process Fast DDS
delivers in-process, and the loop takes the message in its next tick. The launcher composes a
site's nodes this way by default (``graph/scenarios.compose_by_site``; not with ``--process-per-node``);
the parameters stay per node (``-p <node>:<name>:=<value>`` and the params files' node sections).
"""
from __future__ import annotations

import importlib
import inspect
import sys

from rclpy.node import Node

from palpation_ros.ros.process import main_for_all


def node_class(name: str) -> type[Node]:
    """The node class that ``palpation_ros.nodes.<name>`` defines (its ``main()`` runs it alone)."""
    try:
        module = importlib.import_module(f"palpation_ros.nodes.{name}")
    except ModuleNotFoundError as err:
        raise ValueError(f"unknown node '{name}': no module palpation_ros.nodes.{name}") from err
    classes = [c for c in vars(module).values()
               if inspect.isclass(c) and issubclass(c, Node) and c.__module__ == module.__name__]
    if len(classes) != 1:
        raise ValueError(f"palpation_ros.nodes.{name} defines {len(classes)} node classes, not one")
    return classes[0]


def main(args=None) -> None:
    argv = sys.argv if args is None else args
    names = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if not names:
        raise SystemExit("usage: python -m palpation_ros.ros.compose <node> [<node> ...] [--ros-args ...]")
    main_for_all([node_class(name) for name in names], argv)


if __name__ == "__main__":
    main()
