"""Bring-up of several winches in one process (cable-vernier bringup) and the launch file."""
import ast
import dataclasses
import importlib
import importlib.util
import inspect
import os
from pathlib import Path
import subprocess
import sys
import time
import uuid

from cable_vernier.core.errors import ConfigError
from cable_vernier.app.bringup import (bridge_parameters, create_nodes, load_bringup,
                                       parse_bringup, WinchSpec)
import pytest
from rclpy.parameter import Parameter
from ros_helpers import RosContext, spin_until
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
import yaml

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
        assert names == sorted([f'/winch{i}/winch_{k}' for i in range(1, 5)
                                for k in ('estimator', 'sim')] + ['/cdpr_monitor'])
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


def test_sample_file_starts_the_monitor_of_its_robot_and_it_publishes_the_pose():
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped
    spec = load_bringup(str(SAMPLE))
    assert spec.monitor == {'robot': 'cdpr4', 'period': 0.01, 'publish_strain_prior': False,
                            'publish_length_prior': False}
    # Lengths set by hand (the simulators' initial lengths: one platform at (7, 8.5, 4.25)),
    # so the estimators publish at once and the monitor has every cable.
    spec = dataclasses.replace(spec, winches=[dataclasses.replace(
        w, estimator={**w.estimator, 'initial_length': w.sim['sim.initial_length']})
        for w in spec.winches])
    with RosContext() as ros:
        nodes = create_nodes(spec, context=ros.context)
        for node in nodes:
            ros.executor.add_node(node)
        [monitor] = [n for n in nodes if n.get_fully_qualified_name() == '/cdpr_monitor']
        assert monitor.robot.names == ['winch1', 'winch2', 'winch3', 'winch4']
        assert monitor.p['period'] == 0.01 and monitor.p['publish_strain_prior'] is False
        assert monitor.get_parameter('publish_length_prior').value is False
        probe = ros.node('probe')
        poses, statuses = [], []
        probe.create_subscription(PoseWithCovarianceStamped, '/platform_pose', poses.append,
                                  100)
        probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
            s for s in m.status if s.name == '/cdpr_monitor: consistency'), 100)
        assert spin_until(ros.executor, lambda: len(poses) > 20 and statuses, 30.0), \
            (len(poses), monitor.counters, monitor.monitor.counters)
        p = poses[-1].pose.pose.position
        assert abs(p.x - 7.0) < 0.01 and abs(p.y - 8.5) < 0.01 and abs(p.z - 4.25) < 0.01
        assert spin_until(ros.executor, lambda: statuses[-1].level == b'\x00', 10.0), \
            statuses[-1].message
        assert 'consistent' in statuses[-1].message


@pytest.mark.parametrize('monitor, key', [
    (3, 'monitor'),
    ({}, 'monitor.robot'),
    ({'robot': 'cdpr8_6dof'}, 'monitor.robot'),       # winch5..8 are not in the file
])
def test_bad_monitor_sections_name_the_key(monitor, key):
    winches = [{'name': f'winch{i}'} for i in range(1, 5)]
    with pytest.raises(ConfigError) as info:
        parse_bringup({'winches': winches, 'monitor': monitor})
    assert info.value.key == key
    if monitor == {'robot': 'cdpr8_6dof'}:
        assert 'winch winch5 is not a winch of this file' in info.value.message


def test_a_missing_robot_file_names_the_monitor_key(tmp_path):
    with pytest.raises(ConfigError) as info:
        parse_bringup({'winches': [{'name': 'winch1'}],
                       'monitor': {'robot': str(tmp_path / 'none.yaml')}})
    assert info.value.key.startswith('monitor.robot'), info.value.key


@pytest.mark.parametrize('params, key', [
    ({'perod': 0.01}, 'monitor.perod'),
    ({'period': -1.0}, 'monitor.period'),
])
def test_monitor_parameters_the_node_rejects_name_the_key(params, key):
    winches = [{'name': f'winch{i}', 'sim': False} for i in range(1, 5)]
    with RosContext() as ros:
        with pytest.raises(ConfigError) as info:
            create_nodes(parse_bringup({'winches': winches,
                                        'monitor': {'robot': 'cdpr4', **params}}),
                         context=ros.context)
        assert info.value.key == key, str(info.value)


def test_ros2_control_sample_remaps_the_inputs_and_commands_the_controller():
    spec = load_bringup(str(ROOT / 'config' / 'bringup_ros2_control.yaml'))
    assert [w.name for w in spec.winches] == [f'winch{i}' for i in range(1, 5)]
    # Namespaces of their own: test_security reads /winch1..4's entities off the graph, where
    # a node of this test could linger a moment after it is destroyed.
    spec = dataclasses.replace(spec, winches=[dataclasses.replace(w, name=f'rc_{w.name}')
                                              for w in spec.winches])
    with RosContext() as ros:
        nodes = create_nodes(spec, context=ros.context)
        assert [n.get_fully_qualified_name() for n in nodes] == [
            f'/rc_winch{i}/winch_estimator' for i in range(1, 5)]
        for i, node in enumerate(nodes):
            ns = f'/rc_winch{i + 1}'
            topics = {sub.topic_name for sub in node.subscriptions}
            assert topics == {'/joint_states', f'{ns}/color_readings', f'{ns}/drive_fault',
                              f'{ns}/strain_prior', f'{ns}/length_prior'}
            assert node.command_pub.topic_name == '/winch_velocity_controller/commands'
            assert node.p['auto_init.command_index'] == i
            assert node.p['drum_joint'] == f'drum{i + 1}'


@pytest.mark.parametrize('remap', [[], {'joint_states': 'a b'}, {'joint states': '/x'},
                                   {'joint_states': 'x:=y'}])
def test_bad_remappings_name_the_key(remap):
    with pytest.raises(ConfigError) as info:
        parse_bringup({'winches': [{'name': 'a', 'remap': remap}]})
    assert info.value.key.startswith('winches[0].remap'), info.value.key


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
            # the file's monitor section: /cdpr_monitor runs too (no lengths yet: WARN)
            from diagnostic_msgs.msg import DiagnosticArray
            monitor = []
            probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: monitor.extend(
                s for s in m.status if s.name == '/cdpr_monitor: consistency'), 10)
            assert spin_until(ros.executor, lambda: monitor, 15.0), 'no cdpr_monitor'
            assert monitor[-1].message == 'no lengths yet'
        process.terminate()
        code = process.wait(timeout=15)
        assert code == 0, process.stderr.read()[-3000:]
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


def keywords(call):
    return {k.arg: k.value for k in call.keywords if k.arg}


def console_scripts():
    """setup.py's console_scripts entry points, {name: (module, function)}, read statically."""
    tree = ast.parse((ROOT / 'setup.py').read_text())
    setup_call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                      and getattr(n.func, 'id', '') == 'setup')
    entries = ast.literal_eval(keywords(setup_call)['entry_points'])['console_scripts']
    out = {}
    for entry in entries:
        name, target = (part.strip() for part in entry.split('='))
        module, function = target.split(':')
        out[name] = (module, function)
    return out


def test_launch_file_matches_the_entry_points_and_the_bringup_statically():
    # launch and launch_ros come with full ROS installs only (the test above is skipped
    # here): read the launch file as source and check what it would start.
    source = (ROOT / 'launch' / 'cable_vernier.launch.py').read_text()
    tree = ast.parse(source)
    # Everything it imports from this package exists.
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module.startswith('cable_vernier'):
            module = importlib.import_module(node.module)
            for alias in node.names:
                assert hasattr(module, alias.name), (node.module, alias.name)
    # One Node per executable of setup.py but the command line, each in its namespace
    # with the parameters `cable-vernier bringup` gives it.
    scripts = console_scripts()
    nodes = {}
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, 'id', '') == 'Node':
            kw = keywords(call)
            assert ast.literal_eval(kw['package']) == 'cable_vernier'
            executable = ast.literal_eval(kw['executable'])
            assert executable not in nodes, executable
            nodes[executable] = {k: ast.unparse(v) for k, v in kw.items()}
    assert set(nodes) == set(scripts) - {'cable-vernier'}
    assert set(nodes) == {'winch_estimator', 'winch_sim', 'can_bridge', 'cdpr_monitor'}
    for executable in nodes:
        # The entry point exists, and its node is named like the executable (the
        # README's /winch1/winch_estimator).
        module, function = scripts[executable]
        module = importlib.import_module(module)
        assert callable(getattr(module, function))
        names = [inspect.signature(cls).parameters['node_name'].default
                 for _, cls in inspect.getmembers(module, inspect.isclass)
                 if cls.__module__ == module.__name__
                 and 'node_name' in inspect.signature(cls).parameters]
        assert names == [executable], (executable, names)
    fields = {f.name for f in dataclasses.fields(WinchSpec)}
    for executable, side in (('winch_estimator', 'estimator'), ('winch_sim', 'sim')):
        assert side in fields
        assert nodes[executable]['namespace'] == 'winch.name'
        assert nodes[executable]['parameters'] == f'[{{**spec.common, **winch.{side}}}]'
    assert nodes['winch_estimator']['remappings'] == 'list(winch.remap.items())'
    assert nodes['can_bridge']['namespace'] == "'/'"
    assert nodes['can_bridge']['parameters'] == '[bridge_parameters(spec)]'
    assert nodes['cdpr_monitor']['namespace'] == "'/'"
    assert nodes['cdpr_monitor']['parameters'] == '[monitor]'
    # Its arguments are the bring-up file (the default one loads) and the robot.
    declared = [c for c in ast.walk(tree) if isinstance(c, ast.Call)
                and getattr(c.func, 'id', '') == 'DeclareLaunchArgument']
    assert [ast.literal_eval(c.args[0]) for c in declared] == ['bringup', 'robot']
    used = [ast.literal_eval(c.args[0]) for c in ast.walk(tree) if isinstance(c, ast.Call)
            and getattr(c.func, 'id', '') == 'LaunchConfiguration']
    assert used == ['bringup', 'robot']
    spec = load_bringup(ast.literal_eval(keywords(declared[0])['default_value']))
    assert spec.winches


# --- winches on a CAN bus (`can` section) ---------------------------------------------------

CAN_SAMPLE = ROOT / 'config' / 'bringup_cdpr4_can.yaml'
REAL = {'mode': 'real', 'interface': 'virtual', 'channel': 'unused'}


def real_bus(channel, **extra):
    return {**REAL, 'channel': channel, **extra}


def test_can_sample_is_the_real_robot_bus():
    spec = load_bringup(str(CAN_SAMPLE))
    assert spec.can.mode == 'real'
    assert (spec.can.interface, spec.can.channel, spec.can.bitrate) == ('socketcan', 'can0',
                                                                        500000)
    assert [w.winch_id for w in spec.winches] == [0, 1, 2, 3]
    assert all(w.sim is None for w in spec.winches)
    params = bridge_parameters(spec)
    assert params['winches'] == ['winch1', 'winch2', 'winch3', 'winch4']
    assert params['winch_ids'] == [0, 1, 2, 3]
    assert params['config_files'] == ['paper29'] * 4


def winch(name, **keys):
    return {'name': name, **keys}


@pytest.mark.parametrize('data, key', [
    ({'can': 3, 'winches': [winch('a')]}, 'can'),
    ({'can': {}, 'winches': [winch('a')]}, 'can.mode'),
    ({'can': {'mode': 'fake'}, 'winches': [winch('a')]}, 'can.mode'),
    ({'can': {'mode': 'simulated', 'chanel': 'x'}, 'winches': [winch('a')]}, 'can.chanel'),
    ({'can': {'mode': 'real', 'channel': 'can0'}, 'winches': [winch('a')]}, 'can.interface'),
    ({'can': {'mode': 'real', 'interface': 'socketcan'}, 'winches': [winch('a')]},
     'can.channel'),
    ({'can': real_bus('x', interface='sockcan'), 'winches': [winch('a')]}, 'can.interface'),
    ({'can': real_bus(True), 'winches': [winch('a')]}, 'can.channel'),
    ({'can': real_bus('x', bitrate=-1), 'winches': [winch('a')]}, 'can.bitrate'),
    ({'can': real_bus('x', bitrate='500k'), 'winches': [winch('a')]}, 'can.bitrate'),
    ({'can': real_bus('x', dbc=3), 'winches': [winch('a')]}, 'can.dbc'),
    ({'can': real_bus('x', bridge='fast'), 'winches': [winch('a')]}, 'can.bridge'),
    ({'can': real_bus('x', bridge={'winch_ids': [3]}), 'winches': [winch('a')]},
     'can.bridge.winch_ids'),
    ({'can': real_bus('x', bridge={'channel': 'y'}), 'winches': [winch('a')]},
     'can.bridge.channel'),
    ({'can': {'mode': 'simulated', 'bridge': {'frame_id': 'm'}}, 'winches': [winch('a')]},
     'can.bridge.frame_id'),
    ({'winches': [winch('a', winch_id=1)]}, 'winches[0].winch_id'),
    ({'can': REAL, 'winches': [winch('a', winch_id=16)]}, 'winches[0].winch_id'),
    ({'can': REAL, 'winches': [winch('a', winch_id=True)]}, 'winches[0].winch_id'),
    ({'can': REAL, 'winches': [winch('a', winch_id=1), winch('b')]}, 'winches[1].winch_id'),
    ({'can': REAL, 'winches': [winch('a', sim={'rate': 100.0})]}, 'winches[0].sim'),
    ({'can': {'mode': 'simulated'}, 'winches': [winch('a', sim=False)]}, 'winches[0].sim'),
    ({'can': REAL, 'winches': [winch('a', estimator={'drum_joint': 'j'}), winch('b')]},
     'winches[1].estimator.drum_joint'),
])
def test_bad_can_keys_name_the_key(data, key):
    with pytest.raises(ConfigError) as info:
        bridge_parameters(parse_bringup(data))
    assert info.value.key == key, str(info.value)


@pytest.mark.parametrize('data, key', [
    ({'can': real_bus('fresh', bridge={'heartbeat_tolerence': 2.0}), 'winches': [winch('a')]},
     'can.bridge.heartbeat_tolerence'),
    ({'can': real_bus('fresh', bridge={'heartbeat_tolerance': 0.5}), 'winches': [winch('a')]},
     'can.bridge.heartbeat_tolerance'),
    # the bridge decodes with config_file's geometry: a different one per node would give
    # wrong lengths, so it is an error
    ({'can': real_bus('fresh'), 'winches': [winch('a', estimator={'mast': {'sensors': 5}})]},
     'winches[0].estimator.mast.sensors'),
    ({'can': real_bus('fresh'), 'common': {'drum.counts_per_rev': 2048},
      'winches': [winch('a')]}, 'common.drum.counts_per_rev'),
    ({'can': real_bus('fresh'), 'common': {'colour_file': 'x'}, 'winches': [winch('a')]},
     'common.colour_file'),
    ({'can': {'mode': 'simulated'}, 'winches': [winch('a', sim={'sim': {'seeed': 1}})]},
     'winches[0].sim.sim.seeed'),
    ({'can': {'mode': 'simulated'}, 'winches': [winch('a', sim={'can.winch_id': 3})]},
     'winches[0].sim.can.winch_id'),
    ({'can': {'mode': 'simulated'}, 'winches': [winch('a', sim={'mast.sensors': 5})]},
     'winches[0].sim.mast.sensors'),
    ({'can': {'mode': 'simulated'}, 'winches': [winch('a', estimator={'drum_joint': 'j'})]},
     'winches[0].estimator.drum_joint'),
    ({'can': real_bus('fresh', dbc='no/such.dbc'), 'winches': [winch('a')]}, 'can.dbc'),
    ({'can': {'mode': 'simulated', 'dbc': 'no/such.dbc'}, 'winches': [winch('a')]}, 'can.dbc'),
])
def test_can_parameters_the_nodes_reject_name_the_key(data, key):
    if data['can'].get('channel') == 'fresh':     # a bus of its own
        data = {**data, 'can': {**data['can'], 'channel': f'test-{uuid.uuid4()}'}}
    with RosContext() as ros:
        with pytest.raises(ConfigError) as info:
            create_nodes(parse_bringup(data), context=ros.context)
        assert info.value.key == key, str(info.value)


def follow(node, topic, kind=JointState):
    """The last message of a topic, kept in a one-entry dict."""
    last = {}
    node.create_subscription(kind, topic, lambda m: last.__setitem__('msg', m), 100)
    return last


def drive_and_compare(ros, estimator, command_topic, length_topic, truth, velocity=4.0,
                      meanwhile=None):
    """Set the estimator to the true length, drive the drum for a while, stop; the length
    the estimator publishes must have followed the truth. Returns the travel in m."""
    probe = ros.node(f'driver_{uuid.uuid4().hex[:6]}')
    lengths = follow(probe, length_topic)
    command = probe.create_publisher(Float64, command_topic, 10)
    tick = (lambda: True) if meanwhile is None else meanwhile

    def waiting(condition, timeout=10.0):
        return spin_until(ros.executor, lambda: tick() and condition(), timeout)
    assert waiting(lambda: truth() is not None)
    start = truth()
    estimator.set_parameters([Parameter('initial_length', value=start)])
    assert waiting(lambda: 'msg' in lengths and abs(lengths['msg'].position[0] - start) < 1e-3)
    assert waiting(lambda: command.get_subscription_count() > 0)

    def moving():
        command.publish(Float64(data=velocity))
        return abs(truth() - start) > 0.25
    assert waiting(moving, 15.0), 'the drum did not move on drum_velocity_command'
    command.publish(Float64(data=0.0))
    settled = {'last': None, 'since': time.monotonic()}

    def at_rest():        # the truth unchanged for 0.3 s: the drive has stopped
        now = truth()
        if now != settled['last']:
            settled['last'], settled['since'] = now, time.monotonic()
        return time.monotonic() - settled['since'] > 0.3
    assert waiting(at_rest)
    # Between colour events the length is the encoder's times the estimated drum radius:
    # within a few per cent of the travel; a wrong encoder scale or sign is far off.
    travel = truth() - start
    assert waiting(lambda: abs(lengths['msg'].position[0] - truth()) <
                   0.05 * abs(travel) + 0.002, 5.0), (lengths['msg'].position[0], truth())
    return travel


def test_real_bus_runs_estimators_and_one_bridge_for_the_robots_devices():
    """Mode real on python-can's virtual interface standing for the robot's bus: the test
    plays the robot's CAN devices (winch ids 5 and 9, not the list positions)."""
    from cable_vernier.can.devices import SimulatedCanDevices, simulated_winch
    from cable_vernier.config_file import load_config
    from cable_vernier.core.simulator import SimScenario
    import can

    channel = f'test-{uuid.uuid4()}'
    spec = parse_bringup({'common': {'config_file': 'paper29'},
                          'can': real_bus(channel, bitrate=250000,
                                          bridge={'diagnostics_period': 0.2}),
                          'winches': [winch('east', winch_id=5), winch('west', winch_id=9)]})
    config = load_config('paper29')
    bus = can.Bus(interface='virtual', channel=channel)
    devices = SimulatedCanDevices(bus)
    robot = {'east': devices.add(simulated_winch(5, config, SimScenario.from_mapping(
                 {'initial_length': 17.0}), seed=1)),
             'west': devices.add(simulated_winch(9, config, SimScenario.from_mapping(
                 {'initial_length': 21.0}), seed=2))}

    def step():
        devices.step(0.01)
        return True
    try:
        with RosContext() as ros:
            nodes = create_nodes(spec, context=ros.context)
            for node in nodes:
                ros.executor.add_node(node)
            assert sorted(n.get_fully_qualified_name() for n in nodes) == [
                '/can_bridge', '/east/winch_estimator', '/west/winch_estimator']
            bridge = nodes[-1]
            assert (bridge.p['interface'], bridge.p['channel'], bridge.p['bitrate']) == \
                ('virtual', channel, 250000)
            assert bridge.p['winch_ids'] == [5, 9]
            west = next(n for n in nodes if n.get_namespace() == '/west')

            def truth():
                sample = robot['west'].last_sample
                return None if sample is None else float(sample.true_length)
            travel = drive_and_compare(ros, west, '/west/drum_velocity_command',
                                       '/west/cable_length', truth, meanwhile=step)
            assert abs(travel) > 0.25
            assert robot['west'].commands_received > 0
            assert robot['east'].commands_received == 0          # only its own winch moved
            assert abs(robot['east'].last_sample.true_length - 17.0) < 1e-9
    finally:
        bus.shutdown()


def test_simulated_can_mode_runs_sim_can_bridge_estimator_from_the_sample():
    """The sample robot file rehearsed without the robot: `mode: simulated` and no bus."""
    data = yaml.safe_load(CAN_SAMPLE.read_text())
    data['can'] = {'mode': 'simulated'}
    data['common']['rate'] = 100.0
    data['winches'] = data['winches'][:2]
    data['winches'][1]['sim'] = {'sim': {'initial_length': 18.3, 'seed': 2}}
    spec = parse_bringup(data)
    with RosContext() as ros:
        nodes = create_nodes(spec, context=ros.context)
        for node in nodes:
            ros.executor.add_node(node)
        assert sorted(n.get_fully_qualified_name() for n in nodes) == [
            '/can_bridge', '/winch1/can_winch_sim', '/winch1/winch_estimator',
            '/winch2/can_winch_sim', '/winch2/winch_estimator']
        bridge = nodes[-1]
        assert bridge.p['interface'] == 'virtual' and bridge.p['channel'].startswith(
            'cable_vernier-')
        estimator = next(n for n in nodes if n.get_fully_qualified_name() ==
                         '/winch2/winch_estimator')
        probe = ros.node('truth')
        true_length = follow(probe, '/winch2/true_cable_length')

        def truth():
            return true_length['msg'].position[0] if 'msg' in true_length else None
        assert spin_until(ros.executor, lambda: truth() is not None)
        assert abs(truth() - 18.3) < 1e-9
        travel = drive_and_compare(ros, estimator, '/winch2/drum_velocity_command',
                                   '/winch2/cable_length', truth)
        assert abs(travel) > 0.25


def test_bringup_command_brings_up_a_real_bus_in_another_process(tmp_path):
    """`cable-vernier bringup FILE` with mode real: the bridge opens the bus the file names
    (python-can's virtual interface here) and reports it on /diagnostics beside the
    estimators."""
    from diagnostic_msgs.msg import DiagnosticArray
    channel = f'test-{uuid.uuid4()}'
    # Names of its own: nodes of earlier tests' processes can linger in the DDS graph
    # until their lease runs out.
    tag = uuid.uuid4().hex[:8]
    first, second = f'winch1_{tag}', f'winch2_{tag}'
    robot = tmp_path / 'robot.yaml'
    robot.write_text(yaml.safe_dump({
        'can': real_bus(channel, bitrate=125000, bridge={'diagnostics_period': 0.2}),
        'winches': [winch(first, winch_id=2, estimator={'cable_name': 'c1'}),
                    winch(second, winch_id=7)]}))
    cmd, env = cli('bringup', str(robot), '--duration', '20')
    process = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        with RosContext() as ros:
            probe = ros.node('probe')
            names = {}

            def heard(msg):
                for status in msg.status:
                    names[status.name] = status
            probe.create_subscription(DiagnosticArray, '/diagnostics', heard, 100)
            bus = '/can_bridge: bus'
            assert spin_until(ros.executor, lambda: bus in names and any(
                f'{second}/winch_estimator' in n for n in names), 15.0), sorted(names)
            assert names[bus].hardware_id == f'virtual:{channel}'
            values = {kv.key: kv.value for kv in names[bus].values}
            assert values['state'] == 'up'
            assert {f'/can_bridge: {first}/encoder', f'/can_bridge: {second}/drive'} <= set(names)
            namespaces = {ns for _, ns in probe.get_node_names_and_namespaces()}
            assert {f'/{first}', f'/{second}'} <= namespaces     # the estimators are there
            sims = [(name, ns) for name, ns in probe.get_node_names_and_namespaces()
                    if name == 'winch_sim' and tag in ns]
            assert not sims                                        # and no simulator
        process.terminate()
        code = process.wait(timeout=15)
        assert code == 0, process.stderr.read()[-3000:]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_bringup_command_with_a_bad_can_key_is_one_line(tmp_path, capsys):
    from cable_vernier.cli import main
    bad = tmp_path / 'bad.yaml'
    bad.write_text('can: {mode: real, interface: socketcan}\nwinches:\n  - name: w1\n')
    assert main(['bringup', str(bad), '--duration', '1']) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and 'can.channel: required with mode real' in lines[0], lines


def test_can_defaults_and_a_numeric_channel():
    real = parse_bringup({'can': {'mode': 'real', 'interface': 'kvaser', 'channel': 0},
                          'winches': [winch('a', winch_id=3), winch('b')]})
    assert (real.can.channel, real.can.bitrate) == ('0', 500000)
    assert [w.winch_id for w in real.winches] == [3, 1]
    simulated = parse_bringup({'can': {'mode': 'simulated'}, 'winches': [winch('a')]})
    assert (simulated.can.interface, simulated.can.channel, simulated.can.bitrate) == \
        ('virtual', None, 0)
    assert simulated.winches[0].sim == {}          # a simulator with its defaults
