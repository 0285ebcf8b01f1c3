"""Several nodes in one process: ``python -m palpation_ros.nodes <node> <node> ... --ros-args ...``.

What a ROS 2 component container is for C++ nodes, for this project's nodes: each named module of
this package contributes its node class (``node_class``), the nodes are built in the order given (answerers
before the nodes whose streams they answer) and ``ros/process.spin`` runs them in one thread.

Why: on these VMs a message to another process costs its publisher 50-100 µs of waking that process
(the shared-memory transport's semaphore, ``palpation bench graph``; docs/performance.md), and a node
that answers a 500 Hz stream pays as much again to be woken. Between nodes of one process Fast DDS
delivers in-process, and the loop takes the message in its next tick. The launcher composes a
site's nodes this way by default (``graph/scenarios.compose_by_site``; not with ``--process-per-node``);
the parameters stay per node (``-p <node>:<name>:=<value>`` and the params files' node sections).
"""
from __future__ import annotations

import sys

from palpation_ros.nodes import node_class
from palpation_ros.ros.process import catch_stop_signals, main_for_all


def main(args=None) -> None:
    argv = sys.argv if args is None else args
    names = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if not names:
        raise SystemExit("usage: python -m palpation_ros.nodes <node> [<node> ...] [--ros-args ...]")
    catch_stop_signals()  # before the nodes' modules load: a stop asked meanwhile is kept (SHUTDOWN)
    main_for_all([node_class(name) for name in names], argv)


if __name__ == "__main__":
    main()
