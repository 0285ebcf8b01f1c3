"""ROS parameters from the library's config dataclasses, and the few plain ones nodes declare.

A config's parameters are declared from its dataclass, so names, defaults, descriptions (each field's,
``palpation_ros.config.param``) and validation are the library's; the node adds ranges. A run-time
change is validated by rebuilding the dataclass, then handed to the node.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from palpation_ros.config import description as field_description


def _descriptor(description: str, default, low=None, high=None, read_only: bool = True,
                choices: str = "") -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=description, read_only=read_only, additional_constraints=choices)
    if low is not None:
        if isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
    return descriptor


def declare(node: Node, name: str, default, description: str, low=None, high=None, choices: str = ""):
    """Declare a read-only parameter with a description and, for numbers, a range; return its value.
    An empty list default declares a string array."""
    descriptor = _descriptor(description, default, low, high, choices=choices)
    if isinstance(default, list) and not default:
        node.declare_parameter(name, Parameter.Type.STRING_ARRAY, descriptor)
        try:
            return list(node.get_parameter(name).value or [])
        except ParameterUninitializedException:
            return []
    node.declare_parameter(name, default, descriptor)
    return node.get_parameter(name).value


def node_names(text: str) -> list[str]:
    """``"a, b"`` → ``["a", "b"]``: a comma-separated list of node names from a string parameter."""
    return [name.strip() for name in text.split(",") if name.strip()]


class ConfigParameters:
    """ROS parameters for one library config dataclass, declared with its fields' descriptions and ranges.

    ``ranges`` maps a field to (low, high) for numeric fields; ``on_change`` receives the new, valid
    config when parameters are set at run time (omit it for parameters read only at start). A field
    without a description is refused: the description is what ``ros2 param describe`` shows.
    """

    def __init__(self, node: Node, cls, ranges: dict[str, tuple] | None = None, on_change: Callable | None = None):
        self.node, self.cls, self.on_change = node, cls, on_change
        self.names = []
        ranges = ranges or {}
        for field in dataclasses.fields(cls):
            low, high = ranges.get(field.name, (None, None))
            if not field_description(field):
                raise ValueError(f"{cls.__name__}.{field.name} has no description "
                                 "(give it one with palpation_ros.config.param)")
            descriptor = _descriptor(field_description(field), field.default, low, high, read_only=on_change is None)
            if not node.has_parameter(field.name):
                default = list(field.default) if isinstance(field.default, tuple) else field.default
                node.declare_parameter(field.name, default, descriptor)
            self.names.append(field.name)
        self.config = self._build({name: node.get_parameter(name).value for name in self.names})
        if on_change is not None:
            node.add_on_set_parameters_callback(self._validate)
            node.add_post_set_parameters_callback(self._apply)

    def _build(self, values: dict):
        return self.cls.from_params(dict(values))

    def _validate(self, parameters) -> SetParametersResult:
        mine = {p.name: p.value for p in parameters if p.name in self.names}
        if not mine:
            return SetParametersResult(successful=True)
        current = {name: self.node.get_parameter(name).value for name in self.names}
        try:
            self._build({**current, **mine})
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply(self, parameters) -> None:
        if any(p.name in self.names for p in parameters):
            self.config = self._build({name: self.node.get_parameter(name).value for name in self.names})
            self.on_change(self.config)
