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

from dataclasses import dataclass
import math
from typing import Any, Callable

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.config_file import load_config
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.sequences import format_sequence
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the parameter's type), unit, meaning."""

    name: str
    default: Any
    unit: str
    description: str
    low: float | int | None = None
    high: float | int | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()

    @property
    def type_name(self) -> str:
        return {bool: 'bool', int: 'int', float: 'double', str: 'string'}[type(self.default)]

    def range_text(self) -> str:
        if self.choices:
            return ' / '.join(self.choices)
        if self.low is None:
            return ''
        if isinstance(self.default, int) and not isinstance(self.default, bool):
            return f'[{self.low}, {self.high}]'
        return f'[{self.low:g}, {self.high:g}]'


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    text = spec.description + (f' ({spec.unit})' if spec.unit else '')
    if spec.choices:
        text += f'; one of {", ".join(spec.choices)}'
    result = ParameterDescriptor(name=spec.name, description=text, read_only=spec.read_only)
    if spec.low is not None and isinstance(spec.default, float):
        result.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif spec.low is not None and isinstance(spec.default, int) \
            and not isinstance(spec.default, bool):
        result.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                             step=1)]
    return result


def check_value(spec: ParamSpec, value: Any) -> Any:
    """The value coerced to the parameter's type, or ConfigError naming the parameter."""
    unit = f' {spec.unit}' if spec.unit else ''
    if isinstance(spec.default, bool):
        if not isinstance(value, bool):
            raise ConfigError(spec.name, f'must be true or false (got {value!r})')
        return value
    if isinstance(spec.default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(spec.name, f'must be a number{unit} (got {value!r})')
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(spec.name, f'must be finite (got {value!r})')
    elif isinstance(spec.default, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(spec.name, f'must be an integer (got {value!r})')
    elif isinstance(spec.default, str):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = str(value)   # -p cable.sequence:=12312 arrives as an integer
        if not isinstance(value, str):
            raise ConfigError(spec.name, f'must be a string (got {value!r})')
        if spec.choices and value not in spec.choices:
            raise ConfigError(spec.name, f'must be one of {", ".join(spec.choices)} '
                              f'(got {value!r})')
    if spec.low is not None and not spec.low <= value <= spec.high:
        raise ConfigError(spec.name, f'must be in [{spec.low:g}, {spec.high:g}]{unit} '
                          f'(got {value!r})')
    return value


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


def markdown_table(specs: list[ParamSpec]) -> str:
    """README table of parameters (name, type, unit, range, default, meaning)."""
    lines = ['| parameter | type | unit | range | default | meaning |',
             '| --- | --- | --- | --- | --- | --- |']
    for s in specs:
        default = repr(s.default) if isinstance(s.default, str) else f'{s.default}'
        kind = s.type_name + (', read-only' if s.read_only else '')
        lines.append(f'| `{s.name}` | {kind} | {s.unit} | {s.range_text()} | '
                     f'`{default}` | {s.description} |')
    return '\n'.join(lines)
