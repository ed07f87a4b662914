"""``cable-vernier demo --via can``: the demo with the simulated winches' encoders, colour
sensors and drives on a python-can virtual bus behind a can_bridge node, same --json output.
One winch, a short run and a fast drum keep it near 10 s."""
import json
import os
import subprocess
import sys


def test_demo_via_can_json():
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--via', 'can',
                             '--winches', '1', '--duration', '3', '--init-velocity', '8',
                             '--json', '--plot', ''], capture_output=True, text=True, env=env,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert 'CAN bus virtual' in result.stderr        # the bridge really ran
    [winch] = json.loads(result.stdout)['winches']
    assert {'name', 'initialized', 'init_travel', 'rms', 'max', 'encoder_only_max'} <= set(winch)
    assert winch['name'] == 'winch1' and winch['initialized'] is True
    assert 0.1 < winch['init_travel'] < 30.0
    assert winch['samples'] > 100
    assert 0 < winch['rms'] <= winch['max'] < 0.1
    assert winch['encoder_only_max'] > 0


def test_demo_via_refuses_unknown_paths():
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--via',
                             'serial'], capture_output=True, text=True, env=env, timeout=60)
    assert result.returncode == 2 and '--via' in result.stderr


def test_demo_via_canopen_json():
    """The same demo with CiA 406 encoders and CiA 402 drives (canopen LocalNodes) behind the
    bridge's CANopen path."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--via',
                             'canopen', '--winches', '1', '--duration', '3',
                             '--init-velocity', '8', '--json', '--plot', ''],
                            capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert 'CAN bus virtual' in result.stderr
    [winch] = json.loads(result.stdout)['winches']
    assert winch['initialized'] is True and winch['samples'] > 100
    assert 0 < winch['rms'] <= winch['max'] < 0.1
