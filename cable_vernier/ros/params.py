"""ROS parameters: declared with description, unit and range; the winch config from them.

Every parameter goes through ``declare`` so it carries a ParameterDescriptor (description with
the unit, FloatingPointRange/IntegerRange, read-only flag). Values given at start-up
(``--ros-args -p``, a params file, ``parameter_overrides``) are checked here first, so a bad
one becomes a ``ConfigError`` naming the parameter, which ``run_node`` prints as one line
before exiting non-zero (no traceback).

The winch geometry comes from ``config_file`` (a path or a name in config/, default
``paper29``); every key of that file is also a read-only parameter (``mast.height``,
``cable.sequence``, ``drum.first_layer_radius``, ...) whose default is the file's value, so a
single key can be overridden without writing a file.
"""
from __future__ import annotations

from typing import Any, Callable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.config_file import load_config
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.pipeline.node_parameters import CONFIG_FILE, geometry_specs, winch_config_from
from cable_vernier.pipeline.parameters import check_value, ParamSpec
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)
from rclpy.node import Node
from rclpy.parameter import Parameter


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    text = spec.description + (f' ({spec.unit})' if spec.unit else '')
    if spec.choices:
        text += f'; one of {", ".join(spec.choices)}'
    result = ParameterDescriptor(name=spec.name, description=text, read_only=spec.read_only)
    kind = spec.item_type or type(spec.default)
    if spec.item_type is not None:
        result.type = {int: ParameterType.PARAMETER_INTEGER_ARRAY,
                       str: ParameterType.PARAMETER_STRING_ARRAY}[spec.item_type]
    elif spec.low is not None and kind is float:
        result.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif spec.low is not None and kind is int:
        result.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                             step=1)]
    return result


def declare(node: Node, spec: ParamSpec) -> Any:
    """Declare one parameter with its descriptor; return its checked start-up value."""
    overrides = getattr(node, '_parameter_overrides', {})
    value = spec.default
    if spec.name in overrides:
        value = overrides[spec.name].value
    value = check_value(spec, value)
    node.declare_parameter(spec.name, value, descriptor(spec), ignore_override=True)
    return value


def declare_all(node: Node, specs: list[ParamSpec]) -> dict[str, Any]:
    return {spec.name: declare(node, spec) for spec in specs}


def validate_change(specs: dict[str, ParamSpec],
                    extra: Callable[[str, Any], str | None] | None = None
                    ) -> Callable[[list[Parameter]], Any]:
    """An on-set-parameters callback rejecting wrong types, ranges and choices with a reason."""
    from rcl_interfaces.msg import SetParametersResult

    def callback(parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            spec = specs.get(parameter.name)
            if spec is None:
                continue
            try:
                value = check_value(spec, parameter.value)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            reason = extra(parameter.name, value) if extra else None
            if reason:
                return SetParametersResult(successful=False, reason=f'{parameter.name}: {reason}')
        return SetParametersResult(successful=True)
    return callback


def load_winch_config(node: Node) -> WinchConfig:
    """Declare config_file and the geometry parameters; the validated WinchConfig."""
    source = declare(node, CONFIG_FILE)
    try:
        base = load_config(source)
    except ConfigError as exc:
        raise ConfigError('config_file', f'{source}: {exc}') from None
    values = declare_all(node, geometry_specs(base))
    try:
        return winch_config_from(base, values)
    except ConfigError as exc:
        raise ConfigError(exc.key, exc.message) from None
