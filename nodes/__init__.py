"""The rclpy executables live here, one node per file, each a thin shell over the palpation_ros library.

This package is also the table of which nodes exist (``names``) and what loads one by name
(``node_class``): the ROS layer below loads no node, and ``python -m palpation_ros.nodes <node> ...``
(``__main__.py``) runs several of them in one process.
"""
from __future__ import annotations

import importlib
import inspect
import pkgutil


def names() -> list[str]:
    """The nodes: every module of this package (``_``-named ones are its own machinery)."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.ispkg and not m.name.startswith("_"))


def node_class(name: str) -> type:
    """The node class that ``palpation_ros.nodes.<name>`` defines (its ``main()`` runs it alone)."""
    from rclpy.node import Node

    if name not in names():
        raise ValueError(f"unknown node '{name}'; the nodes are: {', '.join(names())}")
    module = importlib.import_module(f"{__name__}.{name}")
    classes = [c for c in vars(module).values()
               if inspect.isclass(c) and issubclass(c, Node) and c.__module__ == module.__name__]
    if len(classes) != 1:
        raise ValueError(f"{module.__name__} defines {len(classes)} node classes, not one")
    return classes[0]
