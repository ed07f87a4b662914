"""ROS parameters: declared with description, unit and range; the winch config from them.

Every parameter goes through ``declare`` so it carries a ParameterDescriptor (description with
the unit, FloatingPointRange/IntegerRange, read-only flag). Values given at start-up
(``--ros-args -p``, a params file, ``parameter_overrides``) are checked here first, so a bad
one becomes a ``ConfigError`` naming the parameter, which ``run_node`` prints as one line
before exiting non-zero (no traceback).

The winch geometry comes from ``config_file`` (a path or a name in config/, default
``paper29``); every key of that file is also a read-only parameter (``mast.height``,
``cable.sequence``, ``drum.radius``, ...) whose default is the file's value, so a single key
can be overridden without writing a file.
"""
from __future__ import annotations

from typing import Any, Callable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.config_file import load_config
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.sequences import format_sequence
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


CONFIG_FILE = ParamSpec('config_file', 'paper29', '', 'winch configuration YAML: a path, or a '
                        'name in config/ such as paper29; the geometry parameters below default '
                        'to its values', read_only=True)


def geometry_specs(base: WinchConfig) -> list[ParamSpec]:
    """The winch geometry as read-only parameters defaulting to the config file's values."""
    m, c, d = base.mast, base.cable, base.drum
    return [
        ParamSpec('mast.height', float(m.height), 'm', 'h, mast height from its base to the '
                  'cable exit', 0.01, 1000.0, True),
        ParamSpec('mast.sensor_spacing', float(m.sensor_spacing), 'm', 'dm, distance between '
                  'colour sensors', 0.001, 1000.0, True),
        ParamSpec('mast.sensors', m.sensors, '', 'kmax, number of colour sensors, sensor 1 '
                  'lowest', 1, 254, True),
        ParamSpec('cable.mark_spacing', float(c.mark_spacing), 'm', 'dc, distance between '
                  'marks', 0.001, 1000.0, True),
        ParamSpec('cable.sequence', format_sequence(c.sequence), '', 'colour ids of marks '
                  '1..K (digits, or ids separated by commas), mark K nearest the platform',
                  read_only=True),
        ParamSpec('cable.window', c.window, '', 'n, colours in a row that identify a mark',
                  1, 1000, True),
        ParamSpec('cable.dead_length', float(c.dead_length), 'm', 'b, from mark K to the '
                  'attachment point', 0.0, 10000.0, True),
        ParamSpec('cable.mark_width', float(c.mark_width), 'm', 'width of one mark along the '
                  'cable', 0.0001, 100.0, True),
        ParamSpec('drum.radius', float(d.radius), 'm', 'bare drum radius to the first '
                  "layer's cable axis", 0.001, 10.0, True),
        ParamSpec('drum.counts_per_rev', d.counts_per_rev, '', 'encoder counts per drum '
                  'revolution', 1, 1 << 30, True),
        ParamSpec('drum.cable_diameter', float(d.cable_diameter), 'm', 'cable diameter (each '
                  'layer adds one)', 0.0001, 1.0, True),
        ParamSpec('drum.width', float(d.width), 'm', 'axial drum width for the cable',
                  0.001, 100.0, True),
    ]


def load_winch_config(node: Node) -> WinchConfig:
    """Declare config_file and the geometry parameters; the validated WinchConfig."""
    source = declare(node, CONFIG_FILE)
    try:
        base = load_config(source)
    except ConfigError as exc:
        raise ConfigError('config_file', f'{source}: {exc}') from None
    values = declare_all(node, geometry_specs(base))
    mapping: dict[str, Any] = {'name': base.name, 'mast': {}, 'cable': {}, 'drum': {},
                               'palette': [{'id': p.id, 'name': p.name, 'rgb': list(p.rgb)}
                                           for p in base.palette]}
    for name, value in values.items():
        section, key = name.split('.')
        mapping[section][key] = value
    try:
        return WinchConfig.from_mapping(mapping, name=base.name)
    except ConfigError as exc:
        raise ConfigError(exc.key, exc.message) from None
