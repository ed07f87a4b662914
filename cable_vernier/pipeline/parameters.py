"""Parameter tables without rclpy: each parameter's name, default (its type is the parameter's
type), unit, meaning, range or choices, and the one check of a value against them.

The ROS nodes declare from these tables (``ros.params``), bag replay and the documentation
read the same tables, so a parameter means the same everywhere and a bad value gets the same
one-line error naming it."""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from cable_vernier.core.errors import ConfigError

TYPE_NAMES = {bool: 'bool', int: 'int', float: 'double', str: 'string'}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the parameter's type), unit, meaning.

    A list default (of int or str, never empty) makes an array parameter."""

    name: str
    default: Any
    unit: str
    description: str
    low: float | int | None = None
    high: float | int | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()

    @property
    def item_type(self) -> type | None:
        """The element type of an array parameter, None for a scalar."""
        return type(self.default[0]) if isinstance(self.default, list) else None

    @property
    def type_name(self) -> str:
        if self.item_type is not None:
            return TYPE_NAMES[self.item_type] + '[]'
        return TYPE_NAMES[type(self.default)]

    def range_text(self) -> str:
        if self.choices:
            return ' / '.join(self.choices)
        if self.low is None:
            return ''
        if isinstance(self.default, int) and not isinstance(self.default, bool):
            return f'[{self.low}, {self.high}]'
        return f'[{self.low:g}, {self.high:g}]'


def check_scalar(spec: ParamSpec, kind: type, value: Any) -> Any:
    unit = f' {spec.unit}' if spec.unit else ''
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(spec.name, f'must be true or false (got {value!r})')
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(spec.name, f'must be a number{unit} (got {value!r})')
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(spec.name, f'must be finite (got {value!r})')
    elif kind is int:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(spec.name, f'must be an integer (got {value!r})')
    elif kind is str:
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


def check_value(spec: ParamSpec, value: Any) -> Any:
    """The value coerced to the parameter's type, or ConfigError naming the parameter."""
    kind = spec.item_type
    if kind is None:
        return check_scalar(spec, type(spec.default), value)
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(spec.name, f'must be a non-empty list (got {value!r})')
    if not all(isinstance(v, kind) and not isinstance(v, bool) for v in value):
        raise ConfigError(spec.name, f'must be a list of {kind.__name__} (got {value!r})')
    return [check_scalar(spec, kind, v) for v in value]


def markdown_table(specs: list[ParamSpec]) -> str:
    """Documentation table of parameters (name, type, unit, range, default, meaning)."""
    lines = ['| parameter | type | unit | range | default | meaning |',
             '| --- | --- | --- | --- | --- | --- |']
    for s in specs:
        default = repr(s.default) if isinstance(s.default, str) else f'{s.default}'
        kind = s.type_name + (', read-only' if s.read_only else '')
        lines.append(f'| `{s.name}` | {kind} | {s.unit} | {s.range_text()} | '
                     f'`{default}` | {s.description} |')
    return '\n'.join(lines)
