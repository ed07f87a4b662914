"""The lockstep demo (``cable-vernier demo --lockstep``): the topic path and the CANopen path
(simulated CiA 406 encoders and CiA 402 drives, canopen LocalNodes on python-can's virtual
bus, decoded by the bridge's classes) on the same seed, stepped in simulated time. They may
differ by the drive's velocity unit only (the simulator's encoder already quantizes the topic
path's angle): a CANopen sample dropped, doubled or mis-scaled fails here."""
import json
import math
import os
import subprocess
import sys

from cable_vernier.app.demo import DemoOptions
from cable_vernier.app import demo_lockstep
from cable_vernier.app.demo_lockstep import CanopenPath, compare_paths, run_lockstep


def test_lockstep_canopen_path_gives_the_topic_path_figures():
    options = DemoOptions(winches=2, duration=4.0, init_velocity=8.0, seed=1)
    result = compare_paths(options)
    assert result['transport'].get('Heartbeat', 0) > 0        # the devices really talked
    assert 'steps_without_position' not in result['transport']
    for w in result['winches']:
        assert w['samples']['ros'] == w['samples']['canopen'] > 300, w
        samples = w['angle_samples']
        assert samples['ros'] == samples['canopen'] == samples['common'] > 500, w
        # the simulator's encoder quantizes both; the drive's 0x60FF unit may move the drum
        # by a fraction of a count, which can flip one
        assert w['angle_difference_counts_max'] <= 1.0 + 1e-6, w
        assert w['init_time']['ros'] == w['init_time']['canopen'], w
        assert abs(w['max_difference']) < 0.001 and abs(w['rms_difference']) < 0.001, w
        assert 0 < w['max']['canopen'] < 0.02


def test_lockstep_is_reproducible():
    options = DemoOptions(winches=1, duration=2.0, init_velocity=8.0, seed=2, via='canopen')
    first, second = run_lockstep(options), run_lockstep(options)
    a, b = first['winches'][0], second['winches'][0]
    assert a['angles'] == b['angles'] and a['samples'] > 100
    assert a['max'] == b['max'] and a['rms'] == b['rms'] and math.isfinite(a['max'])


def test_demo_lockstep_command_line():
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--lockstep',
                             '--via', 'canopen', '--winches', '1', '--duration', '2',
                             '--init-velocity', '8', '--json'], capture_output=True, text=True,
                            env=env, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    out = json.loads(result.stdout)
    assert out['lockstep'] is True and out['via'] == 'canopen'
    [winch] = out['winches']
    assert winch['initialized'] is True and winch['samples'] > 100
    refused = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--compare'],
                             capture_output=True, text=True, env=env, timeout=60)
    assert refused.returncode == 2 and '--compare' in refused.stderr


class LosingPath(CanopenPath):
    """The CANopen path whose first encoder drops its PDOs for 0.05 s (its fault hook)."""

    steps = 0

    def step(self, dt, commands, stamp):
        self.steps += 1
        self.encoders[0].drop_pdos = 300 <= self.steps < 305
        return super().step(dt, commands, stamp)


def test_the_comparison_sees_lost_pdos(monkeypatch):
    monkeypatch.setitem(demo_lockstep.TRANSPORTS, 'canopen', LosingPath)
    options = DemoOptions(winches=1, duration=1.0, init_velocity=8.0, seed=1)
    [w] = compare_paths(options)['winches']
    samples = w['angle_samples']
    assert samples['ros'] - samples['canopen'] == 5 == samples['ros'] - samples['common']
