"""Node parameters: descriptors with description, unit and range; invalid start-up values stop
the node with one line naming the parameter (in-process and as a real program)."""
import os
import subprocess
import sys

from cable_vernier.core.errors import ConfigError
from cable_vernier.pipeline.parameters import check_value, ParamSpec
from cable_vernier.ros.sim_node import SimNode
import pytest
from rclpy.parameter import Parameter
from ros_helpers import RosContext


def make_sim(ros, **overrides):
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    node = SimNode(context=ros.context, parameter_overrides=params)
    ros.executor.add_node(node)
    return node


def test_every_parameter_has_a_description_and_numbers_a_range():
    with RosContext() as ros:
        node = make_sim(ros)
        names = node._parameters.keys() - {'use_sim_time', 'start_type_description_service'}
        assert {'config_file', 'mast.sensors', 'cable.sequence', 'rate',
                'sim.initial_length', 'sim.sensors.miss'} <= names
        for name in names:
            d = node.describe_parameter(name)
            assert d.description, name
            value = node.get_parameter(name).value
            if isinstance(value, float):
                assert d.floating_point_range, name
            elif isinstance(value, int) and not isinstance(value, bool):
                assert d.integer_range, name


def test_geometry_defaults_to_the_config_file_and_can_be_overridden():
    with RosContext() as ros:
        node = make_sim(ros, config_file='paper40', **{'mast.sensors': 5})
        assert node.config.cable.marks == 40
        assert node.config.mast.sensors == 5
        assert float(node.config.mast.sensor_spacing) == 1.83


@pytest.mark.parametrize('overrides, name', [
    ({'mast.sensors': 0}, 'mast.sensors'),
    ({'mast.sensors': 9}, 'mast.sensors'),          # 9 * 2.4 m does not fit in 15 m
    ({'drum.first_layer_radius': -0.1}, 'drum.first_layer_radius'),
    ({'drum.first_layer_radius': 'big'}, 'drum.first_layer_radius'),
    ({'cable.sequence': '1231231'}, 'cable.sequence'),   # window 123 repeats
    ({'cable.sequence': '12345'}, 'cable.sequence'),     # colours 4, 5 not in the palette
    ({'config_file': 'no_such_winch'}, 'config_file'),
    ({'rate': 0.0}, 'rate'),
    ({'sim.sensors.miss': 1.5}, 'sim.sensors.miss'),
    ({'sim.initial_length': 500.0}, 'sim.'),
])
def test_invalid_values_raise_a_config_error_naming_the_parameter(overrides, name):
    with RosContext() as ros:
        with pytest.raises(ConfigError) as info:
            make_sim(ros, **overrides)
        assert str(info.value).startswith(name), str(info.value)


def test_integers_are_accepted_for_doubles_and_sequences_arrive_as_integers():
    spec = ParamSpec('drum.radius', 0.1, 'm', 'r', 0.001, 10.0)
    assert check_value(spec, 1) == 1.0 and isinstance(check_value(spec, 1), float)
    assert check_value(ParamSpec('cable.sequence', '123', '', 's'), 1231) == '1231'
    with pytest.raises(ConfigError, match='must be one of'):
        check_value(ParamSpec('d', 'coil', '', 'd', choices=('coil', 'uncoil')), 'up')


def run_program(module, *ros_args):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([sys.executable, '-m', module, '--ros-args', *ros_args],
                          capture_output=True, text=True, timeout=60, env=env)


def test_program_exits_non_zero_with_one_line_and_no_traceback():
    result = run_program('cable_vernier.ros.sim_node', '-p', 'mast.sensor_spacing:=20.0')
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith('winch_sim: error: mast.sensor_spacing')
    assert 'Traceback' not in result.stderr


def test_the_estimator_node_declares_every_estimator_field_and_uses_it():
    """One table: every EstimatorParams field is a node parameter (estimator.<field>), and a
    value given to the node reaches its estimator (estimator.shift_alarm was silently
    ignored by the node while replay used it)."""
    from dataclasses import fields

    from cable_vernier.core.estimator import EstimatorParams
    from cable_vernier.ros.estimator_node import EstimatorNode
    changed = {'estimator.shift_alarm': 20.0, 'estimator.background': [10, 20, 30],
               'estimator.coiled_at_zero': 12.5, 'estimator.confirm_events': 3}
    with RosContext() as ros:
        node = EstimatorNode(context=ros.context, parameter_overrides=[
            Parameter(k, value=v) for k, v in changed.items()])
        declared = set(node._parameters)
        assert {f'estimator.{f.name}' for f in fields(EstimatorParams)} <= declared
        p = node.estimator.params
        assert (p.shift_alarm, p.background, p.coiled_at_zero, p.confirm_events) == \
            (20.0, (10, 20, 30), 12.5, 3)
        assert EstimatorNode(context=ros.context, node_name='other').estimator.params == \
            EstimatorParams()
        with pytest.raises(ConfigError, match=r'^estimator.background'):
            EstimatorNode(context=ros.context, node_name='bad', parameter_overrides=[
                Parameter('estimator.background', value=[1, 2])])
