"""The estimator node's parameters as one table, without rclpy: the node declares exactly
these (``ros.estimator_node``), bag replay accepts exactly these from a parameters file (an
unknown one is an error in both), and the documentation is generated from them.

- ``CONFIG_FILE`` and ``geometry_specs``: the winch geometry (``mast.*``, ``cable.*``,
  ``drum.*``), read-only, defaulting to the config file's values;
- ``NODE_SPECS``: the node's own parameters (joint names, auto-init, state file, timing);
- ``ESTIMATOR_SPECS``: ``max_skew`` and every field of the core's EstimatorParams as
  ``estimator.<field>``, generated from the core's own table (unit, meaning, range), so a
  new estimator field is a node parameter with no second list to keep.
"""
from __future__ import annotations

from typing import Any, Mapping

from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import EstimatorParams, parameter_table
from cable_vernier.core.sequences import format_sequence
from cable_vernier.pipeline.parameters import check_value, ParamSpec
from cable_vernier.pipeline.winch import DEFAULT_MAX_SKEW, DEFAULT_STAMP_TOLERANCE

# Declared by rclpy itself on every node.
ROS_BUILTIN = ('use_sim_time', 'start_type_description_service')
GEOMETRY_SECTIONS = ('mast', 'cable', 'drum')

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
        ParamSpec('drum.first_layer_radius', float(d.radius), 'm', 'from the drum axis to '
                  "the axis of the first layer of cable (bare drum radius + cable_diameter / 2)",
                  0.001, 10.0, True),
        ParamSpec('drum.counts_per_rev', d.counts_per_rev, '', 'encoder counts per drum '
                  'revolution', 1, 1 << 30, True),
        ParamSpec('drum.cable_diameter', float(d.cable_diameter), 'm', 'cable diameter',
                  0.0001, 1.0, True),
        ParamSpec('drum.width', float(d.width), 'm', 'axial drum width for the cable',
                  0.001, 100.0, True),
        ParamSpec('drum.layer_pitch', float(d.layer_pitch), 'm', 'radius added by each layer '
                  '(cable_diameter; about 0.87 of it when the layers nest), a starting value',
                  0.0001, 1.0, True),
        ParamSpec('drum.crossover', float(d.crossover), 'turn', 'turns over which the cable '
                  'climbs to the next layer', 0.0, 1.0, True),
        ParamSpec('drum.turns_per_layer', float(d.turns_per_layer), '', 'turns in one layer '
                  '(width / cable_diameter on a plain drum), a starting value', 1.0, 1e6,
                  True),
    ]


def winch_config_from(base: WinchConfig, values: Mapping[str, Any]) -> WinchConfig:
    """``base`` with the geometry parameters in ``values`` (``mast.height``...) applied."""
    mapping: dict[str, Any] = {'name': base.name, 'mast': {}, 'cable': {}, 'drum': {},
                               'palette': [{'id': p.id, 'name': p.name, 'rgb': list(p.rgb)}
                                           for p in base.palette]}
    for spec in geometry_specs(base):
        section, key = spec.name.split('.')
        mapping[section][key] = values.get(spec.name, spec.default)
    return WinchConfig.from_mapping(mapping, name=base.name)


NODE_SPECS = [
    ParamSpec('drum_joint', 'drum', '', 'name of the drum joint in joint_states',
              read_only=True),
    ParamSpec('cable_name', 'cable', '', 'joint name published in cable_length and the '
              'diagnostics hardware_id', read_only=True),
    ParamSpec('initial_length', 0.0, 'm', 'set the cable length by hand (at start-up or at '
              'any time); 0 = not given', 0.0, 10000.0),
    ParamSpec('initial_length_sigma', 0.001, 'm', 'standard deviation of a length set by hand',
              1e-6, 10.0),
    ParamSpec('auto_init.velocity', 2.0, 'rad/s', 'drum speed while auto-initializing',
              0.001, 1000.0),
    ParamSpec('auto_init.direction', 'coil', '', 'direction of auto-initialization: coil '
              '(length decreasing) or uncoil (paying out)', choices=('coil', 'uncoil')),
    ParamSpec('auto_init.max_travel', 20.0, 'm', 'cable travel after which auto-init gives up',
              0.01, 10000.0),
    ParamSpec('auto_init.timeout', 60.0, 's', 'time after which auto-init gives up',
              0.1, 86400.0),
    ParamSpec('auto_init.stall_timeout', 1.0, 's', 'auto-init fails as stalled when the drum '
              'moved less than a fifth of the commanded angle over this time of its samples',
              0.05, 60.0),
    ParamSpec('auto_init.command_period', 0.05, 's', 'period of drum_velocity_command while '
              'auto-initializing (the winch stops when commands stop)', 0.001, 0.4, True),
    ParamSpec('auto_init.match_timeout', 5.0, 's', 'auto-init first waits this long for a '
              'subscriber of drum_velocity_command (the winch driver), then fails', 0.0,
              600.0),
    ParamSpec('auto_init.command_topic', 'drum_velocity_command', '', 'topic of the drum '
              'velocity command (relative: in the winch\'s namespace), e.g. '
              '/velocity_controller/commands for a ros2_control controller', read_only=True),
    ParamSpec('auto_init.command_type', 'float64', '', 'message of the drum velocity '
              'command: float64 (std_msgs/Float64, rad/s) or float64_array (std_msgs/'
              'Float64MultiArray, the commands of a ros2_control forward_command_controller or '
              'JointGroupVelocityController, one entry per joint)',
              choices=('float64', 'float64_array'), read_only=True),
    ParamSpec('auto_init.command_index', 0, '', 'float64_array: the drum joint\'s entry in '
              'the controller\'s joints', 0, 1023, read_only=True),
    ParamSpec('auto_init.command_size', 1, '', 'float64_array: how many joints the controller '
              'commands; the other entries are sent 0 rad/s (those drums are held still while '
              'auto-init runs: give each winch its own controller if they must keep moving)',
              1, 1024, read_only=True),
    ParamSpec('state_file', '', '', 'file keeping the last length, radius and encoder angle '
              '(and the learned sensor offsets and mark errors) for a warm start after a '
              'restart; empty = none', read_only=True),
    ParamSpec('calibration_file', '', '', 'calibration YAML (cable-vernier calibrate) with '
              'the sensor mounting offsets and mark print errors to start from; empty = '
              'none (learned from zero)', read_only=True),
    ParamSpec('state_save_period', 1.0, 's', 'how often the state file is rewritten while '
              'the length is known', 0.01, 3600.0, True),
    ParamSpec('warm_start_sigma', 0.05, 'm', 'standard deviation of the warm-start prior '
              'from the state file', 1e-6, 100.0, True),
    ParamSpec('diagnostics_period', 1.0, 's', 'period of /diagnostics', 0.01, 3600.0, True),
    ParamSpec('input_timeout', 1.0, 's', 'diagnostics warn when no joint_states came, or none '
              'was used, for this long', 0.01, 3600.0),
    ParamSpec('stamp_tolerance', DEFAULT_STAMP_TOLERANCE, 's', 'inputs stamped further than '
              'this from the node clock are refused as bad input (counter stamp_far); '
              '0 = no check', 0.0, 1e9, True),
    ParamSpec('queue_depth', 1000, '', 'depth of the input subscriptions (reliable, keep '
              'last)', 1, 100000, True),
    ParamSpec('best_effort_inputs', False, '', 'subscribe the inputs best effort (sensor-data '
              'publishers) instead of reliable', read_only=True),
]


def estimator_spec(info: Any) -> ParamSpec:
    """One core estimator parameter as a ROS parameter: an unknown (None) value is 0, the
    background colour an integer array."""
    default = info.default
    description = info.description
    if info.optional:
        default = 0.0
        description = description.replace('None:', '0 =')
    elif isinstance(default, tuple):
        default = list(default)
    return ParamSpec(f'estimator.{info.name}', default, info.unit, description, info.low,
                     info.high, read_only=True, choices=info.choices)


ESTIMATOR_SPECS = [
    ParamSpec('max_skew', DEFAULT_MAX_SKEW, 's', 'inputs are processed in stamp order; a '
              'stream lagging the other by more than this no longer holds it back',
              0.001, 10.0, True),
] + [estimator_spec(info) for info in parameter_table()]

ALL_NODE_SPECS = NODE_SPECS + ESTIMATOR_SPECS


def estimator_params(values: Mapping[str, Any]) -> EstimatorParams:
    """EstimatorParams from ``estimator.*`` values, validated by the core (0 = None for the
    optional ones); absent fields keep their defaults."""
    optional = {info.name for info in parameter_table() if info.optional}
    mapping: dict[str, Any] = {}
    for name, value in values.items():
        if name.startswith('estimator.'):
            key = name.split('.', 1)[1]
            mapping[key] = (value or None) if key in optional else value
    return EstimatorParams.from_mapping(mapping)


def check_parameters(values: Mapping[str, Any], config: WinchConfig) -> dict[str, Any]:
    """``values`` (parameter name -> value, e.g. from a parameters file) checked against the
    node's table for a winch of ``config``: every name must be one the node declares, every
    value of its type and range; ConfigError names the first that is not."""
    specs = {s.name: s for s in [CONFIG_FILE, *geometry_specs(config), *ALL_NODE_SPECS]}
    checked: dict[str, Any] = {}
    for name, value in values.items():
        if name in ROS_BUILTIN:
            continue
        spec = specs.get(name)
        if spec is None:
            raise ConfigError(name, 'not a parameter of winch_estimator (see doc/nodes.md)')
        checked[name] = check_value(spec, value)
    return checked


def known_to_the_node(name: str) -> bool:
    """Whether ``name`` can be a winch_estimator parameter (geometry names are checked
    exactly by ``check_parameters``, against the winch's config)."""
    return (name in ROS_BUILTIN or name == CONFIG_FILE.name
            or name.split('.')[0] in GEOMETRY_SECTIONS
            or any(spec.name == name for spec in ALL_NODE_SPECS))
