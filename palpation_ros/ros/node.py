"""The node contract: what every node of ``nodes/`` is, and all that a node process (``ros/process``) reads
of one, alone or composed with others (``python -m palpation_ros.nodes a b``).

A node is a ``PalpationNode``, an rclpy Node with these members (the defaults are a node that only
answers messages and timers, has no status and holds nothing to close):

- ``loop``: its fixed-rate loop (``ros/loop.FixedRateLoop``), or None. The loops of one process run
  together in its thread, and the fastest takes the messages of the nodes without one;
- ``diagnostics``: its /diagnostics status (``ros/diagnostics.Diagnostics``), whose totals are logged
  when the process stops, or None (the recorder publishes its own);
- ``task``: the node's work as one blocking call in the process's thread, or None. The process runs
  it instead of serving messages and ends when it returns (the bag player's paced playback); it must
  return soon after ``ros/process.SHUTDOWN`` is set;
- ``on_shutdown()``: after a stop request, while the ROS context still serves, what is pending (the
  recorder writes what still waits in its subscriptions); not called after a failure;
- ``close()``: release what the node holds (a bag, a simulator, a terminal); always called once,
  after ``on_shutdown``, before the node is destroyed;
- ``exit_status``: the process's exit status this node asks for (the recorder: 1 after a failed write);
- ``solo_reason`` (class): None if the node may share a process with others; otherwise why not, in
  one line: composing it is refused with that reason (``composition_refusals``);
- ``start_errors`` (class): the exceptions its constructor raises for bad input (a missing bag, an
  existing output directory, no terminal): the process logs them as one error line and exits with 2.

The parameters a node declares from a library config dataclass take their descriptions from the
dataclass (``ros/params.ConfigParameters``).
"""
from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Callable, ClassVar

from rclpy.node import Node

if TYPE_CHECKING:  # loop.py imports ros/process, which imports this module
    from palpation_ros.ros.diagnostics import Diagnostics
    from palpation_ros.ros.loop import FixedRateLoop


class PalpationNode(Node):
    """The base of every node of ``nodes/`` (see the module's text for each member)."""

    solo_reason: ClassVar[str | None] = None
    start_errors: ClassVar[tuple[type[Exception], ...]] = ()
    loop: FixedRateLoop | None = None
    diagnostics: Diagnostics | None = None
    task: Callable[[], None] | None = None
    exit_status: int = 0

    def on_shutdown(self) -> None:
        """What is pending once a stop is requested (the context still serves); nothing by default."""

    def close(self) -> None:
        """Release what the node holds; nothing by default."""


def node_name(node_class: type) -> str:
    """The name a node class has in the nodes' table: its module's (``palpation_ros.nodes.recorder``: recorder),
    also when that module runs as ``__main__`` (``python -m palpation_ros.nodes.recorder``)."""
    module = node_class.__module__
    if module == "__main__" and getattr(sys.modules["__main__"], "__spec__", None) is not None:
        module = sys.modules["__main__"].__spec__.name
    return module.rsplit(".", 1)[-1]


def composition_refusals(node_classes: list[type]) -> list[str]:
    """One line per node class that cannot be one of these in a process: not a PalpationNode, or, among
    several, one with a ``solo_reason``."""
    return [f"{node_name(c)} is not a PalpationNode (palpation_ros/ros/node.py)" if not issubclass(c, PalpationNode)
            else f"{node_name(c)} cannot share a process with other nodes: {c.solo_reason}"
            for c in node_classes
            if not issubclass(c, PalpationNode) or (len(node_classes) > 1 and c.solo_reason is not None)]


def contract_violations(node: Node) -> list[str]:
    """What in a built node breaks the contract (a ``loop`` that is no FixedRateLoop...), one line each."""
    from palpation_ros.ros.diagnostics import Diagnostics
    from palpation_ros.ros.loop import FixedRateLoop

    name = node.get_name()
    if not isinstance(node, PalpationNode):
        return [f"{name} is not a PalpationNode (palpation_ros/ros/node.py)"]
    problems = [f"{name}.{member} is a {type(value).__name__}, not a {kind.__name__} or None"
                for member, value, kind in (("loop", node.loop, FixedRateLoop),
                                            ("diagnostics", node.diagnostics, Diagnostics))
                if value is not None and not isinstance(value, kind)]
    if node.task is not None and not callable(node.task):
        problems.append(f"{name}.task is a {type(node.task).__name__}, not a callable or None")
    if node.task is not None and node.solo_reason is None:
        problems.append(f"{name} has a task, which holds the process's thread, but no solo_reason")
    return problems
