"""The block replay (arrays; what ``cable-vernier replay`` runs) against the per-message
replay (the node's path, one message at a time): the same lengths float for float, the same
stamps, events, counters, last bad input, report and output bag message for message, on
bags with noisy sensors, a dead sensor, reversals, layer changes, pauses, a shared layout
broken by odd messages, and bad messages of every kind mixed in."""
from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from cable_vernier.bag.io import BagReader, BagWriter
from cable_vernier.bag.replay import Replay, replay_bag, WinchSetup
from cable_vernier.bag.replay_blocks import BlockReplay
from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorParams
from cable_vernier.core.simulator import SimScenario, WinchSimulator

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
JS = 'sensor_msgs/msg/JointState'
IMAGE = 'sensor_msgs/msg/Image'
PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
CONFIG = load_config('paper29')
RATE = 500.0


def stamp(t):
    ns = int(round(t * 1e9))
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def joint_state(t, names, positions, frame=''):
    return T[JS](header=T['std_msgs/msg/Header'](stamp=stamp(t), frame_id=frame),
                 name=list(names), position=np.array(positions, dtype=np.float64),
                 velocity=np.zeros(len(positions)), effort=np.zeros(len(positions)))


def image(t, rows, encoding='rgb8', frame='mast', step=None):
    rows = np.ascontiguousarray(rows, dtype=np.uint8)
    channels = 1 if rows.ndim == 1 else rows.shape[1]
    step = channels if step is None else step
    data = np.zeros(rows.shape[0] * step, dtype=np.uint8)
    for k in range(rows.shape[0]):
        data[k * step:k * step + channels] = rows[k]
    return T[IMAGE](header=T['std_msgs/msg/Header'](stamp=stamp(t), frame_id=frame),
                    height=rows.shape[0], width=1, encoding=encoding, is_bigendian=0,
                    step=step, data=data)


def write_bag(path, storage, seconds=9.0, seed=1):
    """Two winches: /w1 (rgb8, layers, every kind of bad message) and /w2 (mono8 ids
    stamped 0.3 ms after the encoder, stored before its joint state); a pause of 0.5 s in
    the middle."""
    sc = SimScenario.from_mapping({
        'initial_length': 40.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
        'sensors': {'misread': 0.02, 'miss': 0.02, 'spurious': 0.01, 'jitter': 0.002},
        'failures': [{'sensor': 3, 'mode': 'dead', 'start': 5.0, 'end': 8.0}]}, CONFIG)
    rng = np.random.default_rng(seed)
    with Writer(path, version=9, storage_plugin=PLUGINS[storage]) as writer:
        conns = {}
        for ns in ('/w1', '/w2'):
            for name, msgtype in (('joint_states', JS), ('color_readings', IMAGE),
                                  ('true_cable_length', JS), ('cable_length', JS)):
                conns[ns, name] = writer.add_connection(f'{ns}/{name}', msgtype,
                                                        typestore=STORE)
        sims = {'/w1': WinchSimulator(CONFIG, sc, seed=seed),
                '/w2': WinchSimulator(CONFIG, sc, seed=seed + 1)}
        ids = {'/w2': None}
        records = []
        for n in range(int(seconds * RATE)):
            t = n / RATE
            velocity = 12.0 if 0.55 < t / seconds < 0.6 else -12.0
            for k, ns in enumerate(('/w1', '/w2')):
                s = sims[ns].step(1.0 / RATE, velocity)
                when = 100.0 + s.stamp + (0.5 if t > seconds / 2 else 0.0)   # the pause
                receive = int(round(when * 1e9)) + 200_000 + 7 * k
                js = joint_state(when, ['drum'], [s.angle])
                if ns == '/w1':
                    im = image(when, s.rgb)
                else:
                    if ids[ns] is None:
                        from cable_vernier.core.colors import ColourClassifier
                        ids[ns] = ColourClassifier(CONFIG.palette, CONFIG.mast.sensors)
                    # a sensor with its own clock: readings between encoder samples
                    im = image(when + 3e-4, np.array(ids[ns].classify_rgb(s.rgb.tolist())),
                               'mono8')
                tr = joint_state(when, ['cable'], [s.true_length])
                first = ('color_readings', im, IMAGE) if ns == '/w2' else \
                    ('joint_states', js, JS)
                second = ('joint_states', js, JS) if ns == '/w2' else \
                    ('color_readings', im, IMAGE)
                batch = [first, second, ('true_cable_length', tr, JS)]
                if ns == '/w1' and n % 7 == 0:
                    batch.append(('cable_length', joint_state(when, ['cable'],
                                                              [s.true_length + 1e-3]), JS))
                if ns == '/w1' and rng.random() < 0.01:
                    batch.append(bad_message(rng, when, s))
                for i, (name, msg, msgtype) in enumerate(batch):
                    data = msg if isinstance(msg, bytes) else STORE.serialize_cdr(msg, msgtype)
                    records.append((receive + 1000 * i, conns[ns, name], data))
        # a recorder's storage order is receive order, with a few late arrivals
        records.sort(key=lambda r: r[0])
        for j in rng.integers(10, len(records) - 10, 15).tolist():
            records[j], records[j + 3] = records[j + 3], records[j]
        for receive, conn, data in records:
            writer.write(conn, receive, data)
    return path


def bad_message(rng, when, s):
    choice = int(rng.integers(10))
    angle = s.angle
    if choice == 0:
        return ('joint_states', b'\x00\x01\x00\x00\x07', JS)               # truncated
    if choice == 1:
        return ('joint_states', joint_state(when, ['drum'], [math.nan]), JS)
    if choice == 2:
        return ('joint_states', joint_state(when, ['other'], [angle]), JS)  # no drum
    if choice == 3:
        return ('joint_states', joint_state(when - 0.3, ['drum'], [angle]), JS)   # back
    if choice == 4:   # another layout, still good: two joints and a frame id
        return ('joint_states', joint_state(when + 1e-4, ['x', 'drum'], [0.0, angle],
                                            'base'), JS)
    if choice == 5:
        return ('color_readings', image(when + 1e-4, s.rgb[:2]), IMAGE)  # 2 rows
    if choice == 6:
        return ('color_readings', image(when + 1e-4, s.rgb, 'rgba8'), IMAGE)
    if choice == 7:   # good, another layout: bgr8 with padded rows
        return ('color_readings', image(when + 1e-4, s.rgb[:, ::-1], 'bgr8', step=4), IMAGE)
    if choice == 8:
        return ('color_readings', b'\x00\x01\x00\x00' + bytes(9), IMAGE)
    return ('true_cable_length', b'\x00\x01', JS)


def setups():
    params = EstimatorParams(coiled_at_zero=62.0, path_length=16.0)
    return [WinchSetup('/w1', CONFIG, params=params),
            WinchSetup('/w2', CONFIG, params=params, max_skew=0.05)]


def run(path, out, per_message, block=700):
    writer = BagWriter(out, 'mcap').open()
    try:
        with BagReader(path) as bag:
            replay = Replay(bag, setups(), writer, per_message=per_message)
            report = BlockReplay(replay, block).run() if not per_message else replay.run()
    finally:
        writer.close()
    with BagReader(out) as bag:
        written = [(topic, timestamp, bytes(data))
                   for topic, _, timestamp, data in bag.raw_messages()]
    winches = [(w.stamps, w.lengths, w.length_ns, w.events, w.truth_stamps, w.truth,
                w.recorded, w.undecodable, w.pipeline.last_reason, w.first_stamp,
                w.next_diagnostics, dict(w.pipeline.counters),
                w.pipeline.estimator.counters, w.pipeline.estimator.transitions)
               for w in replay.winches]
    return report, winches, written, replay


@pytest.fixture(scope='module', params=['mcap', 'sqlite3'])
def bag(request, tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp('blocks') / f'bag_{request.param}',
                     request.param)


def test_block_replay_is_the_per_message_replay(bag, tmp_path):
    expected = run(bag, tmp_path / 'per_message', True)
    got = run(bag, tmp_path / 'blocks', False)
    report, winches, written, replay = expected
    c = report['winches'][0]['counters']
    # the bag has what it should exercise
    assert c['bad_joint_states'] and c['bad_color_readings'] and c['undecodable']
    assert c['stamp_backwards'] and c['lengths_published'] > 1000
    assert replay.winches[0].pipeline.estimator.counters['layer_changes'] > 0
    assert report['winches'][1]['samples'] > 1000
    assert got[0] == expected[0]
    for mine, theirs in zip(got[1], expected[1]):
        assert mine == theirs
    assert len(got[2]) == len(expected[2]) and got[2] == expected[2]


EXPECTED = {}


@pytest.mark.parametrize('block', [61, 100_000])
def test_any_block_size_and_no_output_bag(bag, block):
    if bag not in EXPECTED:
        EXPECTED[bag] = replay_bag(bag, setups=setups(), per_message=True)[0]
    expected = EXPECTED[bag]
    with BagReader(bag) as reader:
        got = BlockReplay(Replay(reader, setups()), block).run()
    assert got == expected
    if block > 61:
        report, _ = replay_bag(bag, setups=setups())   # the default path
        assert report == expected


def test_the_command_gives_the_same_with_per_message(bag, tmp_path, capsys):
    import json
    from cable_vernier.cli import main
    reports = []
    for flag in ([], ['--per-message']):
        assert main(['replay', str(bag), '--json', *flag]) == 0
        reports.append(json.loads(capsys.readouterr().out))
    assert reports[0] == reports[1] and reports[0]['winches'][0]['samples'] > 0
