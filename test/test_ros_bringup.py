"""Bring-up of several winches in one process (cable-vernier bringup) and the launch file."""
import importlib.util
import os
from pathlib import Path
import subprocess
import sys

from cable_vernier.core.errors import ConfigError
from cable_vernier.ros.bringup import create_nodes, load_bringup, parse_bringup
import pytest
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import JointState

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / 'config' / 'bringup_cdpr4.yaml'


def test_sample_file_has_four_winches_in_their_namespaces():
    spec = load_bringup(str(SAMPLE))
    assert [w.name for w in spec.winches] == ['winch1', 'winch2', 'winch3', 'winch4']
    assert spec.winches[0].estimator['auto_init.velocity'] == 3.0   # nested -> dotted
    assert spec.common['config_file'] == 'paper29'


@pytest.mark.parametrize('data, key', [
    ({'winches': []}, 'winches'),
    ({'winch': [{'name': 'a'}]}, 'winch'),
    ({'winches': [{'name': 'a', 'estimater': {}}]}, 'winches[0].estimater'),
    ({'winches': [{'name': '1a'}]}, 'winches[0].name'),
    ({'winches': [{'name': 'a'}, {'name': 'a'}]}, 'winches[1].name'),
    ({'winches': [{'name': 'a', 'sim': 3}]}, 'winches[0].sim'),
    ({'winches': [{'name': 'a', 'estimator': {'auto_init': {'velocity': None}}}]},
     'winches[0].estimator.auto_init.velocity'),
])
def test_bad_files_name_the_key(data, key):
    with pytest.raises(ConfigError) as info:
        parse_bringup(data)
    assert info.value.key == key


@pytest.mark.parametrize('data, key', [
    ({'winches': [{'name': 'a', 'estimator': {'auto_init': {'velocty': 1.0}}}]},
     'winches[0].estimator.auto_init.velocty'),
    ({'winches': [{'name': 'a', 'sim': {'sim': {'initial_length': -1.0}}}]},
     'winches[0].sim.sim.initial_length'),
    ({'common': {'colour_file': 'x'}, 'winches': [{'name': 'a'}]}, 'common.colour_file'),
    ({'common': {'mast.sensors': 99}, 'winches': [{'name': 'a'}]}, 'common.mast.sensors'),
])
def test_unknown_or_invalid_parameters_name_the_key(data, key):
    with RosContext() as ros:
        with pytest.raises(ConfigError) as info:
            create_nodes(parse_bringup(data), context=ros.context)
        assert info.value.key == key, str(info.value)


def test_nodes_of_every_winch_run_in_their_namespaces():
    with RosContext() as ros:
        nodes = create_nodes(load_bringup(str(SAMPLE)), context=ros.context)
        for node in nodes:
            ros.executor.add_node(node)
        names = sorted(n.get_fully_qualified_name() for n in nodes)
        assert names == sorted(f'/winch{i}/winch_{k}' for i in range(1, 5)
                               for k in ('estimator', 'sim'))
        estimator3 = next(n for n in nodes if n.get_fully_qualified_name() ==
                          '/winch3/winch_estimator')
        assert estimator3.p['cable_name'] == 'cable3'
        estimator3.set_parameters([Parameter('initial_length', value=19.819)])
        probe = ros.node('probe')
        lengths = []
        probe.create_subscription(JointState, '/winch3/cable_length', lengths.append, 100)
        assert spin_until(ros.executor, lambda: len(lengths) > 5)
        assert lengths[-1].name == ['cable3']
        assert abs(lengths[-1].position[0] - 19.819) < 1e-3


def cli(*args, timeout=60):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return [sys.executable, '-m', 'cable_vernier.cli', *args], env


def test_bringup_command_runs_the_winches_in_another_process():
    cmd, env = cli('bringup', str(SAMPLE), '--duration', '20')
    process = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        with RosContext() as ros:
            probe = ros.node('probe')
            seen = {}
            for i in (1, 4):
                probe.create_subscription(JointState, f'/winch{i}/true_cable_length',
                                          lambda m, i=i: seen.__setitem__(i, m.position[0]),
                                          10)
            assert spin_until(ros.executor, lambda: len(seen) == 2, 15.0), 'no data'
            assert abs(seen[1] - 14.893) < 1e-6 and abs(seen[4] - 16.698) < 1e-6
        process.terminate()
        assert process.wait(timeout=15) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_bringup_command_with_a_bad_file_is_one_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('winches:\n  - name: w1\n    estimator: {queue_depth: 0}\n')
    cmd, env = cli('bringup', str(bad), '--duration', '1')
    result = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'winches[0].estimator.queue_depth: must be in' in lines[0]


def test_launch_file_describes_every_node():
    pytest.importorskip('launch', reason='launch is not in the ROS 2 wheels (full installs)')
    pytest.importorskip('launch_ros')
    spec = importlib.util.spec_from_file_location('cv_launch',
                                                  ROOT / 'launch' / 'cable_vernier.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert description.entities
