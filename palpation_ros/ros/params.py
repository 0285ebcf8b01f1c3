"""ROS parameters from the library's config dataclasses, and the few plain ones nodes declare.

A config's parameters are declared from its dataclass, so names, defaults and validation are the
library's; the node adds descriptions and ranges. A run-time change is validated by rebuilding the
dataclass, then handed to the node.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

# Descriptions of the configs that several nodes declare (the arm model, the pad).
ROBOT_DOCS = {
    "finger_opening_m": "finger prismatic position at which the fingers are locked (m)",
    "tool_parent_frame": "URDF frame carrying the tactile pad",
    "tool_offset_xyz_m": "pad origin in the parent frame (m)",
    "ready_joint_positions_rad": "joint positions both arms start at (rad)",
}
PAD_DOCS = {"rows": "taxel rows (along the pad's x)", "cols": "taxel columns (along the pad's y)",
            "taxel_pitch_m": "taxel spacing (m)", "samples_per_taxel": "contact samples per taxel pitch"}
HAND_DOCS = {"hand_stiffness_n_per_m": "the hand's impedance toward its target (N/m)",
             "hand_damping_ns_per_m": "the hand's damping (N·s/m)",
             "hand_rotational_stiffness_nm_per_rad": "the hand's rotational stiffness (N·m/rad)",
             "hand_rotational_damping_nms_per_rad": "the hand's rotational damping (N·m·s/rad)"}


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
    """ROS parameters for one library config dataclass, declared with descriptions and ranges.

    ``ranges`` maps a field to (low, high) for numeric fields; ``on_change`` receives the new, valid
    config when parameters are set at run time (omit it for parameters read only at start).
    """

    def __init__(self, node: Node, cls, descriptions: dict[str, str], ranges: dict[str, tuple] | None = None,
                 on_change: Callable | None = None):
        self.node, self.cls, self.on_change = node, cls, on_change
        self.names = []
        ranges = ranges or {}
        for field in dataclasses.fields(cls):
            low, high = ranges.get(field.name, (None, None))
            descriptor = _descriptor(descriptions.get(field.name, field.name.replace("_", " ")), field.default,
                                     low, high, read_only=on_change is None)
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
