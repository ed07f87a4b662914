"""Several winches in one process: an estimator and (optionally) a simulator per winch, each
in the winch's namespace, all in one executor.

Bring-up file (YAML)::

    common:                  # parameters given to every node (geometry, joint names...)
      config_file: paper29
    winches:
      - name: winch1         # the namespace, /winch1
        estimator:           # parameters of /winch1/winch_estimator
          cable_name: cable1
          auto_init: {velocity: 4.0}     # nested mappings are dotted: auto_init.velocity
        sim:                 # parameters of /winch1/winch_sim; `sim: false` = no simulator
          sim.initial_length: 14.9

Every key is checked: an unknown top-level key, winch key or parameter name is a ConfigError
naming it (``winches[0].estimator.auto_init.velocty: unknown parameter``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import re
from typing import Any, Mapping

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.config_file import read_yaml
from cable_vernier.core.errors import ConfigError
from rclpy.node import Node
from rclpy.parameter import Parameter

NAME_PATTERN = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
ALWAYS_DECLARED = {'use_sim_time', 'start_type_description_service'}


@dataclass
class WinchSpec:
    name: str
    estimator: dict[str, Any] = field(default_factory=dict)
    sim: dict[str, Any] | None = field(default_factory=dict)   # None: no simulator


@dataclass
class BringupSpec:
    winches: list[WinchSpec]
    common: dict[str, Any] = field(default_factory=dict)


def flatten(data: Mapping[str, Any], key: str, prefix: str = '') -> dict[str, Any]:
    """Nested parameter mappings -> dotted names; ConfigError naming a bad entry."""
    out: dict[str, Any] = {}
    for name, value in data.items():
        if not isinstance(name, str) or not name:
            raise ConfigError(f'{key}.{name}', 'parameter names must be strings')
        full = f'{prefix}{name}'
        if isinstance(value, Mapping):
            out.update(flatten(value, key, f'{full}.'))
        elif value is None:
            raise ConfigError(f'{key}.{full}', 'has no value')
        else:
            out[full] = list(value) if isinstance(value, tuple) else value
    return out


def parse_bringup(data: Any) -> BringupSpec:
    if not isinstance(data, Mapping):
        raise ConfigError('<root>', 'a bring-up file is a mapping with `winches`')
    for key in data:
        if key not in ('common', 'winches'):
            raise ConfigError(str(key), 'unknown key (expected common, winches)')
    common_raw = data.get('common') or {}
    if not isinstance(common_raw, Mapping):
        raise ConfigError('common', 'must be a mapping of parameters')
    common = flatten(common_raw, 'common')
    winches_raw = data.get('winches')
    if not isinstance(winches_raw, list) or not winches_raw:
        raise ConfigError('winches', 'must be a non-empty list')
    winches = []
    seen = set()
    for i, w in enumerate(winches_raw):
        key = f'winches[{i}]'
        if not isinstance(w, Mapping):
            raise ConfigError(key, 'must be a mapping with name, estimator, sim')
        for k in w:
            if k not in ('name', 'estimator', 'sim'):
                raise ConfigError(f'{key}.{k}', 'unknown key (expected name, estimator, sim)')
        name = w.get('name')
        if not isinstance(name, str) or not NAME_PATTERN.match(name):
            raise ConfigError(f'{key}.name', f'must be a ROS name such as winch1 (got {name!r})')
        if name in seen:
            raise ConfigError(f'{key}.name', f'{name!r} appears twice')
        seen.add(name)
        est = w.get('estimator') or {}
        if not isinstance(est, Mapping):
            raise ConfigError(f'{key}.estimator', 'must be a mapping of parameters')
        sim_raw = w.get('sim', {})
        if sim_raw is False:
            sim = None
        elif sim_raw is None or isinstance(sim_raw, Mapping):
            sim = flatten(sim_raw or {}, f'{key}.sim')
        else:
            raise ConfigError(f'{key}.sim', 'must be a mapping of parameters or false')
        winches.append(WinchSpec(name, flatten(est, f'{key}.estimator'), sim))
    return BringupSpec(winches, common)


def load_bringup(path: str) -> BringupSpec:
    try:
        return parse_bringup(read_yaml(path))
    except ConfigError as exc:
        if exc.key == str(path) or str(path) in exc.key:
            raise
        raise ConfigError(f'{path}: {exc.key}', exc.message) from None


def make_node(kind: str, namespace: str, common: dict[str, Any], own: dict[str, Any],
              where: str, **kwargs: Any) -> Node:
    """One node with the common and its own parameters; own parameters it lacks are errors."""
    from cable_vernier.ros.estimator_node import EstimatorNode
    from cable_vernier.ros.sim_node import SimNode
    factory = EstimatorNode if kind == 'estimator' else SimNode
    overrides = [Parameter(k, value=v) for k, v in {**common, **own}.items()]
    try:
        node = factory(namespace=namespace, parameter_overrides=overrides, **kwargs)
    except ConfigError as exc:
        origin = where if exc.key in own or exc.key not in common else 'common'
        raise ConfigError(f'{origin}.{exc.key}', exc.message) from None
    unknown = sorted(set(own) - set(node._parameters) - ALWAYS_DECLARED)
    if unknown:
        node.destroy_node()
        raise ConfigError(f'{where}.{unknown[0]}', 'unknown parameter')
    return node


def create_nodes(spec: BringupSpec, **kwargs: Any) -> list[Node]:
    """Estimator (and simulator) nodes of every winch; destroys them all on an error."""
    nodes: list[Node] = []
    try:
        for i, winch in enumerate(spec.winches):
            where = f'winches[{i}]'
            nodes.append(make_node('estimator', f'/{winch.name}', spec.common,
                                   winch.estimator, f'{where}.estimator', **kwargs))
            if winch.sim is not None:
                nodes.append(make_node('sim', f'/{winch.name}', spec.common, winch.sim,
                                       f'{where}.sim', **kwargs))
        declared = set().union(*(node._parameters for node in nodes))
        unknown = sorted(set(spec.common) - declared)
        if unknown:
            raise ConfigError(f'common.{unknown[0]}', 'unknown parameter')
    except Exception:
        for node in nodes:
            node.destroy_node()
        raise
    return nodes


def run_bringup(path: str, duration: float | None = None, args: list[str] | None = None) -> int:
    """``cable-vernier bringup FILE``: every node of the file in one executor."""
    from cable_vernier.ros.runner import run_nodes
    spec = load_bringup(path)
    return run_nodes('cable-vernier bringup', lambda: create_nodes(spec), args=args,
                     duration=duration)
