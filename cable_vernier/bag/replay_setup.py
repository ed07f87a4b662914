"""What replay knows of a bag's winches before it reads a message: which winches the bag
holds (a ``NS/color_readings`` topic per winch), and each one's set-up (``WinchSetup``) from
the estimator node's own parameters, checked against the node's table
(``pipeline.node_parameters``), so that a parameters file means the same to the node and to
replay."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cable_vernier.bag.errors import MissingTopicError
from cable_vernier.bag.io import BagReader
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import EstimatorParams
from cable_vernier.pipeline.node_parameters import (check_parameters, estimator_params,
                                                    GEOMETRY_SECTIONS, known_to_the_node,
                                                    winch_config_from)
from cable_vernier.pipeline.winch import DEFAULT_MAX_SKEW, DEFAULT_STAMP_TOLERANCE


def topic_in(namespace: str, name: str) -> str:
    return f'{namespace}/{name}' if namespace != '/' else f'/{name}'


def namespace_of(topic: str, name: str) -> str | None:
    suffix = '/' + name
    if not topic.endswith(suffix):
        return None
    return topic[:-len(suffix)] or '/'


def find_winches(bag: BagReader) -> list[str]:
    """Namespaces of the bag that hold a ``color_readings`` topic, sorted."""
    found = sorted(ns for topic in bag.topics
                   if (ns := namespace_of(topic, 'color_readings')) is not None)
    if not found:
        have = ', '.join(sorted(bag.topics)) or 'none'
        raise MissingTopicError(bag.name, 'color_readings',
                                f'no .../color_readings topic: no winch to replay (topics: '
                                f'{have})')
    return found


@dataclass
class WinchSetup:
    """What replay needs to know about one winch (what the node has as parameters)."""

    namespace: str
    config: WinchConfig
    drum_joint: str = 'drum'
    cable_name: str = 'cable'
    initial_length: float = 0.0          # > 0: set by hand before the first input
    initial_length_sigma: float = 0.001
    params: EstimatorParams | None = None
    max_skew: float = DEFAULT_MAX_SKEW
    stamp_tolerance: float = DEFAULT_STAMP_TOLERANCE   # s; 0 = no check (as the node)
    calibration_file: str = ''           # sensor offsets and mark errors to start from


# The node parameters a replay uses besides the geometry and estimator.* (the others, e.g.
# auto_init.*, are checked and have no effect offline).
REPLAY_KEYS = ('drum_joint', 'cable_name', 'initial_length', 'initial_length_sigma',
               'max_skew', 'stamp_tolerance', 'calibration_file')


def flatten(mapping: dict, prefix: str = '') -> dict[str, Any]:
    """{'estimator': {'miss': 0.1}} -> {'estimator.miss': 0.1} (ROS parameter names)."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def node_parameters(document: Any, namespace: str, source: str = 'params') -> dict[str, Any]:
    """The estimator node's parameters for ``namespace`` from a ROS 2 parameters file
    (``/**``, ``winch_estimator`` and ``NS/winch_estimator`` entries, the most specific last).

    As on the node: a wildcard entry (``/**``, ``NS/**``) serves every node, so what it holds
    for other nodes is left out; a name in an entry for winch_estimator itself must be one of
    the node's parameters (``setup_from_parameters`` refuses the others)."""
    if not isinstance(document, dict):
        raise ConfigError(source, 'not a ROS 2 parameters file (a mapping of node names)')
    ns = '' if namespace == '/' else namespace
    chosen: dict[str, Any] = {}
    for key in ('/**', 'winch_estimator', '/winch_estimator', f'{ns}/**',
                f'{ns}/winch_estimator', f'{ns.lstrip("/")}/winch_estimator'):
        entry = document.get(key)
        if isinstance(entry, dict):
            values = entry.get('ros__parameters')
            if not isinstance(values, dict):
                raise ConfigError(f'{source}: {key}', 'needs a ros__parameters mapping')
            values = flatten(values)
            if key.endswith('/**'):
                values = {k: v for k, v in values.items() if known_to_the_node(k)}
            chosen.update(values)
    return chosen


def setup_from_parameters(namespace: str, values: dict[str, Any], base: WinchConfig,
                          load: Any, source: str = 'params') -> WinchSetup:
    """A WinchSetup from the node's parameters, checked against the node's own table
    (``pipeline.node_parameters``): config_file + geometry, drum_joint, cable_name,
    initial_length, max_skew, stamp_tolerance, estimator.*. A parameter the node does not
    declare is an error here too, so a parameters file means the same to both."""
    config = load(str(values['config_file'])) if 'config_file' in values else base
    try:
        checked = check_parameters(values, config)
        geometry = {k: v for k, v in checked.items() if k.split('.')[0] in GEOMETRY_SECTIONS}
        if geometry:
            config = winch_config_from(config, geometry)
        setup = WinchSetup(namespace, config, params=estimator_params(checked))
    except ConfigError as exc:
        raise ConfigError(f'{source}: {exc.key}', exc.message) from exc
    for key in REPLAY_KEYS:
        if key in checked:
            setattr(setup, key, checked[key])
    return setup
