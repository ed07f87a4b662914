"""``cable-vernier demo`` end to end: real nodes over DDS, auto-init through the services,
tracking against the simulated truth. One winch, a short run and fast drums keep it near
10 s (the full demo takes about a minute, see doc/benchmarks.md)."""
import json
import os
from pathlib import Path
import subprocess
import sys

from cable_vernier.core.kinematics import cable_lengths, Frame, Trajectory
import numpy as np


def test_kinematics_lengths_are_distances_to_the_corners():
    frame = Frame()
    anchors, attachments = frame.anchors(), frame.attachments()
    centre = np.array([10.0, 10.0, 5.0])
    lengths = cable_lengths(anchors, attachments, centre)
    # Symmetric platform in the middle: four equal cables, sqrt(9.5^2 + 9.5^2 + 10^2).
    assert np.allclose(lengths, np.sqrt(2 * 9.5 ** 2 + 10.0 ** 2))
    path = Trajectory.around(frame.centre())
    assert np.allclose(path.length_rates(0.0, anchors, attachments), 0.0, atol=1e-6)
    assert np.allclose(path.position(0.0), path.position(path.period))


def test_demo_json_reports_every_winch(tmp_path):
    plot = tmp_path / 'errors.png'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    # (a fault on the one winch: relayed, never flagged, one cable gives no pose)
    result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--winches',
                             '1', '--duration', '3', '--init-velocity', '8', '--json',
                             '--fault', 'winch1:offset=0.02', '--fault-at', '1',
                             '--plot', str(plot)], capture_output=True, text=True, env=env,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    data = json.loads(result.stdout)
    [winch] = data['winches']
    assert {'name', 'initialized', 'init_travel', 'rms', 'max', 'encoder_only_max'} <= set(winch)
    assert winch['name'] == 'winch1' and winch['initialized'] is True
    assert 0.1 < winch['init_travel'] < 30.0
    assert winch['samples'] > 100
    assert 0 < winch['rms'] <= winch['max'] < 0.1
    assert winch['encoder_only_max'] > 0
    # the schema of the robot figures; the winch's own errors are its estimator's
    assert set(data['platform']) >= {'position_rms', 'position_max', 'orientation_rms'}
    assert data['platform']['position_rms'] is None          # one cable: no pose
    [fault] = data['faults']
    assert fault == {'winch': 'winch1', 'kind': 'offset', 'value': 0.02, 'injected_at': 1.0,
                     'flagged_at': None, 'named': False}
    assert data['false_flags'] == 0
    assert Path(plot).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert '%' in result.stderr          # the progress bar


def test_demo_refuses_more_winches_than_the_robot_has_and_a_bad_fault():
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--winches',
                             '5'], capture_output=True, text=True, env=env, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip() == ('cable-vernier: error: --winches: the robot cdpr4 has 4 '
                                     'winches (got 5)')
    for fault, words in (('winch9:offset=0.02', "no winch 'winch9'"),
                         ('winch1:drift=1', 'must be WINCH:offset=M')):
        result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--fault',
                                 fault], capture_output=True, text=True, env=env, timeout=60)
        assert result.returncode == 2 and words in result.stderr, result.stderr
