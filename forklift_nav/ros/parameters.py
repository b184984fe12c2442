"""A node's parameters from its `Schema` (`forklift_nav.params.schema`): declared, read, guarded.

`declare` gives every parameter a descriptor with its description, unit, range or choices and
read-only flag, and returns the values the node starts with, checked by the schema (a bad one
is a `ParamError`, which `ros.node_main.run_node` reports as one fatal line). `ParameterGuard`
refuses a run-time change that the schema or the node's own check refuses, with the reason,
and hands the accepted values to the node.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from forklift_nav.params.schema import Param, Schema, Value


def descriptor(param: Param) -> ParameterDescriptor:
    """The ROS descriptor of one parameter."""
    unit = f' [{param.unit}]' if param.unit else ''
    desc = ParameterDescriptor(description=param.description + unit,
                               read_only=param.read_only)
    if param.choices:
        desc.additional_constraints = param.constraint()
    if param.low is not None and param.high is not None:
        if param.kind is int:
            desc.integer_range = [IntegerRange(from_value=int(param.low),
                                               to_value=int(param.high), step=0)]
        elif param.kind is float:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(param.low), to_value=float(param.high), step=0.0)]
    return desc


def declare(node: Node, schema: Schema) -> dict[str, Value]:
    """Declare the schema's parameters on `node`; their start values, checked."""
    for param in schema:
        node.declare_parameter(param.name, param.default, descriptor(param))
    return schema.check({p.name: node.get_parameter(p.name).value for p in schema})


class ParameterGuard:
    """Run-time changes: checked by the schema and `check(candidate)`, then `apply`-ed.

    `check` gets all values as they would be after the change and raises ValueError (or
    KeyError, TypeError) to refuse it; `apply(values, changed)` runs after rclpy has set
    them. Refusals are logged with their reason and answered with it.
    """

    def __init__(self, node: Node, schema: Schema, values: dict[str, Value],
                 check: Callable[[dict[str, Value]], Any],
                 apply: Callable[[dict[str, Value], list[Parameter]], None]) -> None:
        self.values = values
        self._node, self._schema, self._check, self._apply = node, schema, check, apply
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    def _candidate(self, changes: list[Parameter]) -> dict[str, Value]:
        return {**self.values, **self._schema.check({p.name: p.value for p in changes})}

    def _validate(self, changes: list[Parameter]) -> SetParametersResult:
        try:
            self._check(self._candidate(changes))
        except (ValueError, KeyError, TypeError) as exc:
            self._node.get_logger().warning(f'parameter change refused: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _applied(self, changes: list[Parameter]) -> None:
        self.values = self._candidate(changes)
        self._apply(self.values, changes)
        self._node.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in changes))
