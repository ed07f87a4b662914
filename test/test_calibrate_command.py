"""``cable-vernier calibrate BAG`` on a bag written by another writer (rosbags directly, from
the core simulator with a mast and a cable built off nominal): the calibration file it writes,
loaded by replay through the node's parameter ``calibration_file``, and shown by the report."""
import json

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from cable_vernier.bag.io import BagReader
from cable_vernier.bag.replay import replay_open_bag, WinchSetup
from cable_vernier.calibration_file import read_calibration
from cable_vernier.cli import main
from cable_vernier.config_file import load_config
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import EstimatorParams
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from cable_vernier.pipeline.node_parameters import check_parameters
from test_bag_replay import image, joint_state  # the same messages

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
JS = 'sensor_msgs/msg/JointState'
IMAGE = 'sensor_msgs/msg/Image'
CONFIG = load_config('paper29')
OFFSETS = [0.004, -0.0035, 0.001, -0.004, 0.0025, -0.001]
MARK_ERRORS = [float(v) for v in np.random.default_rng(5).uniform(-0.003, 0.003, 29)]
ESTIMATOR = {'estimator.coiled_at_zero': 62.0, 'estimator.path_length': 16.0}


@pytest.fixture(scope='module')
def built_bag(tmp_path_factory):
    sc = SimScenario.from_mapping({
        'initial_length': 30.0, 'rate': 200.0, 'seed': 4,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
        'sensors': {'jitter': 0.002, 'misread': 0.02, 'miss': 0.02, 'spurious': 0.01},
        'tolerances': {'sensor_offsets': OFFSETS, 'mark_errors': MARK_ERRORS},
        'trajectory': [{'length': 28.0, 'speed': 0.3}, {'length': 58.0, 'speed': 1.0},
                       {'length': 8.0, 'speed': 1.0}, {'length': 40.0, 'speed': 1.0}]}, CONFIG)
    path = tmp_path_factory.mktemp('bags') / 'built'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {name: writer.add_connection(f'/w1/{name}', msgtype, typestore=STORE)
                 for name, msgtype in (('joint_states', JS), ('color_readings', IMAGE),
                                       ('true_cable_length', JS))}
        for s in WinchSimulator(CONFIG, sc, seed=sc.seed).run():
            t = 100.0 + s.stamp
            ns = int(round(t * 1e9))
            for i, (name, msg, msgtype) in enumerate((
                    ('joint_states', joint_state(t, 'drum', s.angle), JS),
                    ('color_readings', image(t, s.rgb), IMAGE),
                    ('true_cable_length', joint_state(t, 'cable', s.true_length), JS))):
                writer.write(conns[name], ns + 1000 * i, STORE.serialize_cdr(msg, msgtype))
    return path


def params_file(tmp_path, **extra):
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({'/w1/winch_estimator': {'ros__parameters': {
        **ESTIMATOR, **extra}}}))
    return path


def replay(bag, calibration_file=''):
    params = EstimatorParams(coiled_at_zero=62.0, path_length=16.0, sensor_offset_sigma=0.002,
                             mark_error_sigma=0.002)
    with BagReader(bag) as reader:
        report, runs = replay_open_bag(reader, [WinchSetup(
            '/w1', CONFIG, params=params, calibration_file=calibration_file)])
    w = runs[0]
    truth = np.interp(w.stamps, w.truth_stamps, w.truth)
    return np.abs(np.array(w.lengths) - truth), report['winches'][0]


def test_calibrate_writes_a_file_the_node_loads(built_bag, tmp_path, capsys):
    out = tmp_path / 'w1_calibration.yaml'
    assert main(['calibrate', str(built_bag), '--params', str(params_file(tmp_path)),
                 '-o', str(out), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['pairs'] > 100 and result['out'] == str(out)
    cal = read_calibration(out)
    assert cal['sensors'] == 6 and cal['marks'] == 29 and cal['winch'] == '/w1'
    learned = np.array(cal['sensor_offsets'])
    truth = np.array(OFFSETS)
    # differences are what the events tell (their common shift is not observable)
    gap = (learned - learned.mean()) - (truth - truth.mean())
    assert np.max(np.abs(gap)) < 1.5e-3
    assert np.all(np.abs(gap) < 3.0 * np.array(cal['sensor_offset_sigmas']))
    assert np.array(cal['covariance']).shape == (35, 35)

    # The node's parameter (replay takes the node's parameters): from the start the events
    # are where the calibration puts them, so the first metres are as good as the last.
    check_parameters({'calibration_file': str(out)}, CONFIG)
    fresh, _ = replay(built_bag)
    loaded, summary = replay(built_bag, str(out))
    first = slice(0, len(loaded) // 4)
    rms = [np.sqrt(np.mean(e[first] ** 2)) for e in (loaded, fresh)]
    assert rms[0] < 0.8 * rms[1], rms        # 1.15 against 1.68 mm measured
    # (the max of both runs is the transient right after identification, 5.2-5.3 mm since
    # the drum model: after it, the target)
    assert np.max(loaded[len(loaded) // 4:]) < 5e-3 and np.max(loaded) < 6e-3
    assert summary['final_state'] == 'tracking'

    # The design report shows them.
    assert main(['report', '--no-plots', '--max-sensors', '3', '--calibration', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'The mast and the cable as built' in text and 'sensor offsets o_k, mm' in text


def test_calibration_file_errors(built_bag, tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('calibration: {sensors: 5, marks: 29, sensor_offsets: [0, 0, 0, 0, 0], '
                   'sensor_offset_sigmas: [0.001, 0.001, 0.001, 0.001, 0.001], '
                   'mark_errors: [], mark_error_sigmas: []}\n')
    with pytest.raises(ConfigError, match='5 sensors'):
        replay(built_bag, str(bad))
    bad.write_text('calibration: {sensors: 6}\n')
    with pytest.raises(ConfigError, match='calibration.marks'):
        read_calibration(bad)
    assert main(['calibrate', str(built_bag), '--mark-error-sigma', '0', '-o',
                 str(tmp_path / 'x.yaml')]) == 2
    assert 'mark-error-sigma' in capsys.readouterr().err
