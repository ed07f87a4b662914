"""Several winches in one process: an estimator and (optionally) a simulator per winch, each
in the winch's namespace, all in one executor; optionally behind a CAN bus.

Bring-up file (YAML)::

    common:                  # parameters given to every node (geometry, joint names...)
      config_file: paper29
    can:                     # optional: the winches' sensors and drives are on a CAN bus
      mode: real             # real: estimators + can_bridge; simulated: + simulated devices
      interface: socketcan   # python-can interface, channel and bitrate of the bus
      channel: can0
      bitrate: 500000
      bridge: {heartbeat_tolerance: 2.0}   # other can_bridge parameters
    winches:
      - name: winch1         # the namespace, /winch1
        winch_id: 0          # on CAN: the id of this winch's devices (default: its position)
        estimator:           # parameters of /winch1/winch_estimator
          cable_name: cable1
          auto_init: {velocity: 4.0}     # nested mappings are dotted: auto_init.velocity
        sim:                 # parameters of /winch1/winch_sim; `sim: false` = no simulator
          sim.initial_length: 14.9
        remap:               # optional: topic remappings of this winch's estimator
          joint_states: /joint_states     # e.g. ros2_control's joint_state_broadcaster
    monitor:                 # optional: a cdpr_monitor over these winches (/cdpr_monitor)
      robot: cdpr4           # required: the robot description (config/robots/), whose
      period: 0.01           # winches are winches of this file; other cdpr_monitor parameters

Every key is checked: an unknown top-level key, winch key or parameter name is a ConfigError
naming it (``winches[0].estimator.auto_init.velocty: unknown parameter``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import re
from typing import Any, Mapping
import uuid

import cable_vernier.ros  # noqa: F401 - confines discovery before rclpy loads
from cable_vernier.can.bridge_node import CanBridgeNode
from cable_vernier.can.codec import WINCH_ID_SPAN
from cable_vernier.can.sim_node import CanSimNode
from cable_vernier.config_file import load_config, load_robot, read_yaml
from cable_vernier.core.errors import ConfigError
from cable_vernier.pipeline.node_parameters import known_to_the_node
from cable_vernier.ros.estimator_node import EstimatorNode
from cable_vernier.ros.monitor_node import MonitorNode
from cable_vernier.ros.runner import run_nodes
from cable_vernier.ros.sim_node import SimNode
from rclpy.node import Node
from rclpy.parameter import Parameter

NAME_PATTERN = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
TOPIC_PATTERN = re.compile(r'^[~/]?[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*$')
ALWAYS_DECLARED = {'use_sim_time', 'start_type_description_service'}
CAN_MODES = ('simulated', 'real')
CAN_KEYS = ('mode', 'interface', 'channel', 'bitrate', 'dbc', 'bridge')
WINCH_KEYS = ('name', 'winch_id', 'estimator', 'sim', 'remap')
# can_bridge parameters the bring-up derives (from `can` and the winches), not set by hand
DERIVED_BRIDGE = {'interface': 'can.interface', 'channel': 'can.channel',
                  'bitrate': 'can.bitrate', 'dbc': 'can.dbc', 'winches': 'winches[].name',
                  'winch_ids': 'winches[].winch_id', 'config_files': 'config_file',
                  'drum_joint': 'drum_joint'}
# Node defaults the bridge parameters are derived from (those of winch_estimator/winch_sim).
DEFAULT_CONFIG_FILE = 'paper29'
DEFAULT_DRUM_JOINT = 'drum'
DEFAULT_FRAME_ID = 'mast'
REAL_BITRATE = 500000      # the can_bridge default
# Simulated devices share a loaded Python process with the estimators: heartbeats every
# 0.5 s and a bridge tolerance of 5 periods (as cable_vernier.app.can_path does).
SIM_HEARTBEAT_PERIOD = 0.5
SIM_HEARTBEAT_TOLERANCE = 5.0


@dataclass
class WinchSpec:
    name: str
    estimator: dict[str, Any] = field(default_factory=dict)
    sim: dict[str, Any] | None = field(default_factory=dict)   # None: no simulator
    winch_id: int | None = None        # on CAN; None without a `can` section
    remap: dict[str, str] = field(default_factory=dict)   # the estimator's topic remappings


@dataclass
class CanSpec:
    """The `can` section: the winches' devices are on one bus served by one can_bridge."""

    mode: str                          # 'simulated' or 'real'
    interface: str
    channel: str | None                # None (simulated only): a fresh virtual channel
    bitrate: int                       # 0: leave it as the interface is set up
    dbc: str = ''                      # '' = the shipped config/cable_vernier.dbc
    bridge: dict[str, Any] = field(default_factory=dict)   # other can_bridge parameters


@dataclass
class BringupSpec:
    winches: list[WinchSpec]
    common: dict[str, Any] = field(default_factory=dict)
    can: CanSpec | None = None
    monitor: dict[str, Any] | None = None    # cdpr_monitor parameters ('robot' among them)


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


def parse_can(data: Any) -> CanSpec:
    """The `can` section, every key checked (ConfigError naming it)."""
    import can
    if not isinstance(data, Mapping):
        raise ConfigError('can', 'must be a mapping with mode (simulated or real), interface, '
                          'channel, bitrate')
    for key in data:
        if key not in CAN_KEYS:
            raise ConfigError(f'can.{key}', f'unknown key (expected {", ".join(CAN_KEYS)})')
    mode = data.get('mode')
    if mode not in CAN_MODES:
        raise ConfigError('can.mode', f'must be simulated (simulated devices on a bus) or real '
                          f'(the robot\'s bus, no simulator) (got {mode!r})')
    real = mode == 'real'
    if real:
        for key in ('interface', 'channel'):
            if key not in data:
                raise ConfigError(f'can.{key}', 'required with mode real (the bus of the '
                                  'robot, e.g. interface socketcan, channel can0)')
    interface = data.get('interface', 'virtual')
    if not isinstance(interface, str) or interface not in can.interfaces.VALID_INTERFACES:
        raise ConfigError('can.interface', f'not a python-can interface: {interface!r} '
                          f'(one of {", ".join(sorted(can.interfaces.VALID_INTERFACES))})')
    channel = data.get('channel')
    if channel is not None:
        if isinstance(channel, bool) or not isinstance(channel, (str, int)) or channel == '':
            raise ConfigError('can.channel', f'must be a channel name such as can0 '
                              f'(got {channel!r})')
        channel = str(channel)
    bitrate = data.get('bitrate', REAL_BITRATE if real else 0)
    if isinstance(bitrate, bool) or not isinstance(bitrate, int) \
            or not 0 <= bitrate <= 10_000_000:
        raise ConfigError('can.bitrate', f'must be an integer in [0, 10000000] bit/s, 0 = as '
                          f'the interface is set up (got {bitrate!r})')
    dbc = data.get('dbc', '')
    if not isinstance(dbc, str):
        raise ConfigError('can.dbc', f'must be the path of a DBC file (got {dbc!r})')
    bridge_raw = data.get('bridge') or {}
    if not isinstance(bridge_raw, Mapping):
        raise ConfigError('can.bridge', 'must be a mapping of can_bridge parameters')
    bridge = flatten(bridge_raw, 'can.bridge')
    for key in bridge:
        if key in DERIVED_BRIDGE:
            raise ConfigError(f'can.bridge.{key}', f'set by the bring-up from '
                              f'{DERIVED_BRIDGE[key]}, not here')
        if key == 'frame_id' and not real:
            raise ConfigError('can.bridge.frame_id', "with mode simulated it is the "
                              "simulators' frame_id")
    return CanSpec(mode, interface, channel, bitrate, dbc, bridge)


def parse_winch_id(value: Any, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) \
            or not 0 <= value < WINCH_ID_SPAN:
        raise ConfigError(key, f'must be an integer in 0..{WINCH_ID_SPAN - 1} (got {value!r})')
    return value


def parse_bringup(data: Any) -> BringupSpec:
    if not isinstance(data, Mapping):
        raise ConfigError('<root>', 'a bring-up file is a mapping with `winches`')
    for key in data:
        if key not in ('common', 'can', 'winches', 'monitor'):
            raise ConfigError(str(key), 'unknown key (expected common, can, winches, monitor)')
    common_raw = data.get('common') or {}
    if not isinstance(common_raw, Mapping):
        raise ConfigError('common', 'must be a mapping of parameters')
    common = flatten(common_raw, 'common')
    can_spec = parse_can(data['can']) if 'can' in data else None
    winches_raw = data.get('winches')
    if not isinstance(winches_raw, list) or not winches_raw:
        raise ConfigError('winches', 'must be a non-empty list')
    winches = []
    seen = set()
    ids: dict[int, str] = {}
    for i, w in enumerate(winches_raw):
        key = f'winches[{i}]'
        if not isinstance(w, Mapping):
            raise ConfigError(key, 'must be a mapping with name, estimator, sim')
        for k in w:
            if k not in WINCH_KEYS:
                raise ConfigError(f'{key}.{k}', f'unknown key (expected {", ".join(WINCH_KEYS)})')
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
        winch_id = None
        if can_spec is None:
            if 'winch_id' in w:
                raise ConfigError(f'{key}.winch_id', 'only for winches on a CAN bus (add a '
                                  '`can` section)')
        else:
            winch_id = parse_winch_id(w.get('winch_id', i), f'{key}.winch_id')
            if winch_id in ids:
                raise ConfigError(f'{key}.winch_id', f'{winch_id} is already the id of '
                                  f'{ids[winch_id]} (ids default to the position in the list)')
            ids[winch_id] = name
            if can_spec.mode == 'real' and sim is not None:
                if 'sim' in w:
                    raise ConfigError(f'{key}.sim', 'no simulator on the robot\'s bus (can.mode '
                                      'real): remove it')
                sim = None
            if can_spec.mode == 'simulated' and sim is None:
                raise ConfigError(f'{key}.sim', 'can.mode simulated simulates every winch on '
                                  'the bus (false is for can.mode real)')
        winches.append(WinchSpec(name, flatten(est, f'{key}.estimator'), sim, winch_id,
                                 parse_remap(w.get('remap', {}), f'{key}.remap')))
    monitor = parse_monitor(data['monitor'], [w.name for w in winches]) \
        if 'monitor' in data else None
    return BringupSpec(winches, common, can_spec, monitor)


def parse_monitor(data: Any, winches: list[str]) -> dict[str, Any]:
    """The `monitor` section: cdpr_monitor's parameters, with a robot description whose
    every winch is a winch of the file (the monitor would wait for it forever otherwise)."""
    if not isinstance(data, Mapping):
        raise ConfigError('monitor', 'must be a mapping of cdpr_monitor parameters, with '
                          'robot (a robot description: a path or a name in config/robots/)')
    params = flatten(data, 'monitor')
    robot = params.get('robot')
    if not isinstance(robot, str) or not robot:
        raise ConfigError('monitor.robot', 'required: the robot description (a path or a '
                          f'name in config/robots/) (got {robot!r})')
    try:
        names = load_robot(robot).names
    except ConfigError as exc:
        raise ConfigError(f'monitor.robot: {exc.key}', exc.message) from None
    missing = [n for n in names if n not in winches]
    if missing:
        raise ConfigError('monitor.robot', f'{robot}: winch {missing[0]} is not a winch of '
                          f'this file ({", ".join(winches)})')
    return params


def parse_remap(raw: Any, key: str) -> dict[str, str]:
    """``{topic: new name}`` of one estimator; names as ROS writes them (no spaces, no :=)."""
    if not isinstance(raw, Mapping):
        raise ConfigError(key, 'must be a mapping of topic: new topic')
    remap = {}
    for name, new in raw.items():
        for text in (name, new):
            if not isinstance(text, str) or not TOPIC_PATTERN.match(text):
                raise ConfigError(f'{key}.{name}', f'not a topic name: {text!r}')
        remap[name] = new
    return remap


def remap_arguments(remap: Mapping[str, str]) -> list[str]:
    """The node's command-line arguments for these remappings."""
    if not remap:
        return []
    args = ['--ros-args']
    for name, new in remap.items():
        args += ['-r', f'{name}:={new}']
    return args


def load_bringup(path: str) -> BringupSpec:
    try:
        return parse_bringup(read_yaml(path))
    except ConfigError as exc:
        if exc.key == str(path) or str(path) in exc.key:
            raise
        raise ConfigError(f'{path}: {exc.key}', exc.message) from None


def origin(key: str, own: Mapping[str, Any], common: Mapping[str, Any], where: str) -> str:
    """Where a parameter's value came from: the node's own section or `common`."""
    return where if key in own or key not in common else 'common'


def make_node(kind: str, namespace: str, common: dict[str, Any], own: dict[str, Any],
              where: str, extra: dict[str, Any] | None = None, **kwargs: Any) -> Node:
    """One node with the common and its own parameters; own parameters it lacks are errors.

    ``kind``: estimator, sim, can_sim or monitor; ``extra`` parameters (set by the bring-up)
    win."""
    factory = {'can_sim': CanSimNode, 'estimator': EstimatorNode, 'sim': SimNode,
               'monitor': MonitorNode}[kind]
    if kind == 'estimator':   # `common` serves the simulators too: give the estimator its own
        common = {k: v for k, v in common.items() if known_to_the_node(k)}
    elif kind == 'monitor':   # the winches' parameters are not the monitor's (but use_sim_time)
        common = {k: v for k, v in common.items() if k in ALWAYS_DECLARED}
    overrides = [Parameter(k, value=v) for k, v in {**common, **own, **(extra or {})}.items()]
    try:
        node = factory(namespace=namespace, parameter_overrides=overrides, **kwargs)
    except ConfigError as exc:
        if kind == 'can_sim' and exc.key in ('dbc', 'can.dbc', 'can.interface', 'can.channel'):
            # the bus and DBC of the simulated devices come from the `can` section
            raise ConfigError(f'can.{exc.key.split(".")[-1]}', exc.message) from None
        if extra and exc.key in extra and exc.key not in own:
            raise ConfigError(f'{where}: {exc.key}', exc.message) from None
        raise ConfigError(f'{origin(exc.key, own, common, where)}.{exc.key}',
                          exc.message) from None
    unknown = sorted(set(own) - set(node._parameters) - ALWAYS_DECLARED)
    if unknown:
        node.destroy_node()
        raise ConfigError(f'{where}.{unknown[0]}', 'unknown parameter')
    return node


def bridge_parameters(spec: BringupSpec, channel: str | None = None) -> dict[str, Any]:
    """The can_bridge parameters of a bring-up with a `can` section (also used by the launch
    file): the bus from `can`, one entry per winch, the winch YAML and drum joint its nodes
    use (the simulators' in simulated mode, the estimators' on a real bus)."""
    can_spec = spec.can
    if can_spec is None:
        raise ConfigError('can', 'no can section')
    names, config_files = [], []
    joints: list[tuple[str, str]] = []     # (where it was set, value) per winch
    frames: list[tuple[str, str]] = []
    side = 'sim' if can_spec.mode == 'simulated' else 'estimator'
    for i, winch in enumerate(spec.winches):
        own = (winch.sim if side == 'sim' else winch.estimator) or {}
        values = {**spec.common, **own}
        where = f'winches[{i}].{side}'
        names.append(winch.name)
        config_files.append(str(values.get('config_file', DEFAULT_CONFIG_FILE)))
        joints.append((origin('drum_joint', own, spec.common, where),
                       str(values.get('drum_joint', DEFAULT_DRUM_JOINT))))
        if side == 'sim':
            frames.append((origin('frame_id', own, spec.common, where),
                           str(values.get('frame_id', DEFAULT_FRAME_ID))))
    check_geometry(spec, config_files)
    for label, found in (('drum_joint', joints), ('frame_id', frames)):
        for where, value in found[1:]:
            if value != found[0][1]:
                raise ConfigError(f'{where}.{label}', f'{value!r}, but one can_bridge '
                                  f'publishes one {label} for all its winches (winches[0] '
                                  f'has {found[0][1]!r})')
    result: dict[str, Any] = {
        'interface': can_spec.interface,
        'channel': channel or can_spec.channel or 'can0',
        'bitrate': can_spec.bitrate,
        'dbc': can_spec.dbc,
        'winches': names,
        'winch_ids': [w.winch_id for w in spec.winches],
        'config_files': config_files,
        'drum_joint': joints[0][1],
    }
    if frames:
        result['frame_id'] = frames[0][1]
    if can_spec.mode == 'simulated':
        result['heartbeat_tolerance'] = SIM_HEARTBEAT_TOLERANCE
    result.update(can_spec.bridge)
    return result


def check_geometry(spec: BringupSpec, config_files: list[str]) -> None:
    """A sensor count or encoder resolution set by parameter, not in the config_file the
    bridge decodes with, is an error (the nodes would disagree with the bridge)."""
    sides = ['estimator'] + (['sim'] if spec.can and spec.can.mode == 'simulated' else [])
    for i, (winch, source) in enumerate(zip(spec.winches, config_files)):
        for side in sides:
            own = (winch.sim if side == 'sim' else winch.estimator) or {}
            values = {**spec.common, **own}
            if 'mast.sensors' not in values and 'drum.counts_per_rev' not in values:
                continue
            try:
                config = load_config(source)
            except ConfigError:
                return      # the node reports its config_file itself
            where = f'winches[{i}].{side}'
            for key, expected in (('mast.sensors', config.mast.sensors),
                                  ('drum.counts_per_rev', config.drum.counts_per_rev)):
                if key in values and values[key] != expected:
                    raise ConfigError(f'{origin(key, own, spec.common, where)}.{key}',
                                      f'{values[key]}, but the can_bridge decodes this winch '
                                      f'with {expected} (from config_file {source}): on CAN, '
                                      'give the geometry in config_file')


def make_bridge(spec: BringupSpec, channel: str | None, **kwargs: Any) -> Node:
    params = bridge_parameters(spec, channel)
    own = spec.can.bridge if spec.can else {}
    try:
        node = CanBridgeNode(namespace='/', parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()], **kwargs)
    except ConfigError as exc:
        if exc.key in own:
            raise ConfigError(f'can.bridge.{exc.key}', exc.message) from None
        if exc.key in ('interface', 'channel', 'bitrate', 'dbc'):
            raise ConfigError(f'can.{exc.key}', exc.message) from None
        raise ConfigError(f'can: can_bridge {exc.key}', exc.message) from None
    unknown = sorted(set(own) - set(node._parameters) - ALWAYS_DECLARED)
    if unknown:
        node.destroy_node()
        raise ConfigError(f'can.bridge.{unknown[0]}', 'unknown parameter')
    return node


def check_against_bridge(spec: BringupSpec, bridge: Node, estimators: list[Node],
                         sims: list[Node]) -> None:
    """The bridge decodes with the geometry of its config_files: every estimator (and
    simulator) of a winch must use the same sensor count and encoder resolution, and the
    drum joint the bridge publishes; otherwise lengths would be wrong, not an error."""
    for i, winch in enumerate(spec.winches):
        decoded = bridge.core.by_name[winch.name].spec
        nodes = [('estimator', estimators[i], winch.estimator)]
        if sims:
            nodes.append(('sim', sims[i], winch.sim or {}))
        for side, node, own in nodes:
            where = f'winches[{i}].{side}'
            for key, value, expected in (
                    ('mast.sensors', node.config.mast.sensors, decoded.sensors),
                    ('drum.counts_per_rev', node.config.drum.counts_per_rev,
                     decoded.counts_per_rev)):
                if value != expected:
                    raise ConfigError(f'{origin(key, own, spec.common, where)}.{key}',
                                      f'{value}, but the can_bridge decodes this winch with '
                                      f'{expected} (from config_file '
                                      f'{bridge.p["config_files"][i]}): on CAN, give the '
                                      'geometry in config_file')
            joint = node.p['drum_joint']
            if joint != bridge.p['drum_joint']:
                raise ConfigError(f'{origin("drum_joint", own, spec.common, where)}.drum_joint',
                                  f'{joint!r}, but the can_bridge publishes '
                                  f'{bridge.p["drum_joint"]!r}')


def create_can_nodes(spec: BringupSpec, nodes: list[Node], **kwargs: Any) -> None:
    """Estimators, the simulated CAN winches (simulated mode) and the can_bridge, appended
    to ``nodes`` as they are made (the caller destroys them on an error)."""
    assert spec.can is not None
    simulated = spec.can.mode == 'simulated'
    channel = spec.can.channel
    if simulated and channel is None:
        channel = f'cable_vernier-{uuid.uuid4().hex[:8]}'   # never share a demo's bus
    estimators, sims = [], []
    for i, winch in enumerate(spec.winches):
        where = f'winches[{i}]'
        estimators.append(make_node('estimator', f'/{winch.name}', spec.common,
                                    winch.estimator, f'{where}.estimator',
                                    cli_args=remap_arguments(winch.remap), **kwargs))
        nodes.append(estimators[-1])
    if simulated:
        for i, winch in enumerate(spec.winches):
            where = f'winches[{i}]'
            own = {'can.heartbeat_period': SIM_HEARTBEAT_PERIOD, **(winch.sim or {})}
            extra = {'can.interface': spec.can.interface, 'can.channel': channel,
                     'can.winch_id': winch.winch_id, 'can.dbc': spec.can.dbc}
            for key in extra:
                if key in own:
                    raise ConfigError(f'{where}.sim.{key}', 'set by the bring-up from '
                                      f'{"winch_id" if key == "can.winch_id" else key}')
            sims.append(make_node('can_sim', f'/{winch.name}', spec.common, own,
                                  f'{where}.sim', extra=extra, **kwargs))
            nodes.append(sims[-1])
    bridge = make_bridge(spec, channel, **kwargs)
    nodes.append(bridge)
    check_against_bridge(spec, bridge, estimators, sims)


def create_nodes(spec: BringupSpec, **kwargs: Any) -> list[Node]:
    """Estimator (and simulator) nodes of every winch, the can_bridge when the winches are
    on CAN, and the cdpr_monitor of a `monitor` section; destroys them all on an error."""
    nodes: list[Node] = []
    try:
        if spec.can is not None:
            create_can_nodes(spec, nodes, **kwargs)
        else:
            for i, winch in enumerate(spec.winches):
                where = f'winches[{i}]'
                nodes.append(make_node('estimator', f'/{winch.name}', spec.common,
                                       winch.estimator, f'{where}.estimator',
                                       cli_args=remap_arguments(winch.remap), **kwargs))
                if winch.sim is not None:
                    nodes.append(make_node('sim', f'/{winch.name}', spec.common, winch.sim,
                                           f'{where}.sim', **kwargs))
        winch_nodes = [n for n in nodes if n.get_name() != 'can_bridge']
        if spec.monitor is not None:
            nodes.append(make_node('monitor', '/', spec.common, spec.monitor, 'monitor',
                                   **kwargs))
        declared = set().union(*(node._parameters for node in winch_nodes))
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
    spec = load_bringup(path)
    return run_nodes('cable-vernier bringup', lambda: create_nodes(spec), args=args,
                     duration=duration)
