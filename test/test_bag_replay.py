"""Offline replay over bags written by another writer (rosbags directly, from the core
simulator): every winch found, same lengths whatever the storage order, error statistics
against true_cable_length, outputs in a bag, and clear errors for bad bags."""
import functools
import json
import math

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from cable_vernier.bag.errors import (BagCorruptError, MissingTopicError,
                                      WrongMessageTypeError)
from cable_vernier.bag.io import BagReader
from cable_vernier.bag.replay import replay_bag, WinchSetup
from cable_vernier.bag.replay_stats import RESOLUTION
from cable_vernier.cli import main
from cable_vernier.config_file import load_config
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from cable_vernier.pipeline.winch import EVENT_FIELDS, WinchPipeline

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
JS = 'sensor_msgs/msg/JointState'
IMAGE = 'sensor_msgs/msg/Image'
PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
CONFIG = load_config('paper29')
RATE = 500.0
SECONDS = 8.0   # the estimator needs ~3.5 s of coiling at 12 rad/s to publish a length


def stamp(t):
    ns = int(round(t * 1e9))
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def joint_state(t, name, position):
    return T[JS](header=T['std_msgs/msg/Header'](stamp=stamp(t), frame_id=''), name=[name],
                 position=np.array([position], dtype=np.float64),
                 velocity=np.array([0.0]), effort=np.array([0.0]))


def image(t, rgb, encoding='rgb8'):
    return T[IMAGE](header=T['std_msgs/msg/Header'](stamp=stamp(t), frame_id='mast'),
                    height=rgb.shape[0], width=1, encoding=encoding, is_bigendian=0,
                    step=rgb.shape[1] if rgb.ndim > 1 else 1,
                    data=np.ascontiguousarray(rgb, dtype=np.uint8).reshape(-1))


@functools.lru_cache(maxsize=None)
def sim_messages(seed=1, seconds=SECONDS, velocity=-12.0, start=50.0):
    """(stamp, joint_state, image, truth) per tick of the core simulator."""
    sim = WinchSimulator(CONFIG, SimScenario(), seed=seed)
    out = []
    for _ in range(int(seconds * RATE)):
        s = sim.step(1.0 / RATE, velocity)
        t = start + s.stamp
        out.append((t, joint_state(t, 'drum', s.angle), image(t, s.rgb),
                    joint_state(t, 'cable', s.true_length)))
    return out


def write_bag(path, storage='mcap', winches=('/w1',), colour_first=False, truth=True,
              extra=None, skip=(), first_seed=1):
    """A bag as a recorder would write it; ``colour_first`` stores each colour reading before
    the joint_states of the same stamp (another arrival order)."""
    with Writer(path, version=9, storage_plugin=PLUGINS[storage]) as writer:
        conns = {}
        for k, ns in enumerate(winches):
            for name, msgtype in (('joint_states', JS), ('color_readings', IMAGE),
                                  ('true_cable_length', JS)):
                if (name != 'true_cable_length' or truth) and f'{ns}/{name}' not in skip:
                    conns[f'{ns}/{name}'] = writer.add_connection(f'{ns}/{name}', msgtype,
                                                                  typestore=STORE)
        if extra:
            extra(writer)
        for k, ns in enumerate(winches):
            for t, js, im, tr in sim_messages(seed=first_seed + k):
                receive = int(round(t * 1e9)) + 300_000
                order = [('color_readings', im, IMAGE), ('joint_states', js, JS)] \
                    if colour_first else [('joint_states', js, JS), ('color_readings', im, IMAGE)]
                order.append(('true_cable_length', tr, JS))
                for i, (name, msg, msgtype) in enumerate(order):
                    topic = f'{ns}/{name}'
                    if topic in conns:
                        writer.write(conns[topic], receive + 1000 * i,
                                     STORE.serialize_cdr(msg, msgtype))
    return path


def direct_lengths(seed=1):
    """The node's pipeline fed the simulator's messages in publishing order."""
    pipeline = WinchPipeline(CONFIG)
    lengths = []
    for _, js, im, _ in sim_messages(seed=seed):
        for out in (pipeline.on_joint_state(js), pipeline.on_color_readings(im)):
            lengths += [(s.stamp, s.length) for s, _ in out.lengths]
    lengths += [(s.stamp, s.length) for s, _ in pipeline.flush().lengths]
    return lengths


@pytest.fixture(scope='module')
def mcap_bag(tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp('bags') / 'sim_mcap')


def test_replay_gives_the_pipeline_lengths_and_true_errors(mcap_bag, tmp_path):
    report, runs = replay_bag(mcap_bag, config=CONFIG, out=tmp_path / 'out')
    [winch] = report['winches']
    assert winch['namespace'] == '/w1'
    assert list(zip(runs[0].stamps, runs[0].lengths)) == direct_lengths()
    assert winch['samples'] == len(runs[0].lengths) > 0.3 * SECONDS * RATE
    # Error figures recomputed here from the output bag and the input truth (same stamps).
    with BagReader(mcap_bag) as bag:
        truth = {(m.header.stamp.sec, m.header.stamp.nanosec): m.position[0]
                 for _, _, m in bag.messages(['/w1/true_cable_length'])}
    with BagReader(tmp_path / 'out') as out:
        assert set(out.topics) == {'/w1/cable_length', '/w1/vernier_events', '/diagnostics'}
        lengths = [m for _, _, m in out.messages(['/w1/cable_length'])]
        events = [m for _, _, m in out.messages(['/w1/vernier_events'])]
        diagnostics = [m for _, _, m in out.messages(['/diagnostics'])]
    errors = np.array([abs(m.position[0] - truth[(m.header.stamp.sec, m.header.stamp.nanosec)])
                       for m in lengths])
    assert winch['compared'] == len(errors) == winch['samples']
    assert winch['rms'] == pytest.approx(math.sqrt(np.mean(errors ** 2)), rel=1e-9)
    assert winch['max'] == pytest.approx(errors.max(), rel=1e-9)
    # p99 from replay's histogram: within its stated resolution (relative 2**-11)
    assert winch['p99'] == pytest.approx(np.percentile(errors, 99), rel=RESOLUTION)
    assert [m.name for m in lengths[:1]] == [['cable']]
    first = runs[0].stamps[0]
    assert winch['initialized_at'] == pytest.approx(first - 50.0 - 1 / RATE, abs=1e-6)
    rows = np.concatenate([m.data for m in events]).reshape(-1, len(EVENT_FIELDS))
    assert len(rows) == winch['counters']['events'] > 0
    assert set(rows[:, 6]) <= {0.0, 1.0} and (rows[:, 1] >= 1).all()
    assert len(diagnostics) == pytest.approx(SECONDS, abs=1.5)
    values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert values['state'] == 'tracking' and diagnostics[-1].status[0].level == 0


def test_same_lengths_whatever_the_storage_order_and_format(mcap_bag, tmp_path):
    reference, runs = replay_bag(mcap_bag, config=CONFIG)
    other = write_bag(tmp_path / 'colour_first', 'sqlite3', colour_first=True)
    report, other_runs = replay_bag(other, config=CONFIG)
    assert other_runs[0].lengths == runs[0].lengths
    assert other_runs[0].stamps == runs[0].stamps
    assert report['winches'][0]['rms'] == reference['winches'][0]['rms']


def test_every_winch_found_by_namespace_and_no_truth(tmp_path):
    path = write_bag(tmp_path / 'two', winches=('/cdpr/w1', '/cdpr/w2'), truth=False)
    report, runs = replay_bag(path, config=CONFIG)
    assert [w['namespace'] for w in report['winches']] == ['/cdpr/w1', '/cdpr/w2']
    assert all(w['samples'] > 0 and w['rms'] is None and not w['truth']
               for w in report['winches'])
    assert runs[0].lengths != runs[1].lengths   # different noise seeds, separate estimators


def test_missing_topics_and_wrong_types_are_named(tmp_path):
    path = write_bag(tmp_path / 'no_js', skip=('/w1/joint_states',))
    with pytest.raises(MissingTopicError, match="'/w1/joint_states'"):
        replay_bag(path, config=CONFIG)
    path = write_bag(tmp_path / 'no_colour', skip=('/w1/color_readings',))
    with pytest.raises(MissingTopicError, match='color_readings.*no winch'):
        replay_bag(path, config=CONFIG)
    path = tmp_path / 'wrong'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection('/w1/color_readings', JS, typestore=STORE)
        writer.add_connection('/w1/joint_states', JS, typestore=STORE)
    with pytest.raises(WrongMessageTypeError, match="'/w1/color_readings'.*Image"):
        replay_bag(path, config=CONFIG)


def test_unknown_type_elsewhere_is_ignored_but_named_where_needed(tmp_path, capsys):
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg('float64 value\n', 'my_msgs/msg/Weird'))

    def weird(writer):
        conn = writer.add_connection('/w1/weird', 'my_msgs/msg/Weird', msgdef='',
                                     rihs01='RIHS01_' + '0' * 64)
        writer.write(conn, 1, store.serialize_cdr(store.types['my_msgs/msg/Weird'](value=1.0),
                                                  'my_msgs/msg/Weird'))
    path = write_bag(tmp_path / 'weird', extra=weird)
    report, _ = replay_bag(path, config=CONFIG)
    assert report['winches'][0]['samples'] > 0
    path = tmp_path / 'weird_js'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection('/w1/color_readings', IMAGE, typestore=STORE)
        writer.add_connection('/w1/joint_states', 'my_msgs/msg/Weird', msgdef='',
                              rihs01='RIHS01_' + '0' * 64)
    assert main(['replay', str(path)]) == 2
    err = capsys.readouterr().err
    assert "'/w1/joint_states'" in err and "'my_msgs/msg/Weird'" in err


def test_bad_messages_are_counted_not_fatal(tmp_path):
    messages = sim_messages(seconds=1.0)
    path = tmp_path / 'bad'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        js = writer.add_connection('/w1/joint_states', JS, typestore=STORE)
        im = writer.add_connection('/w1/color_readings', IMAGE, typestore=STORE)
        for i, (t, j, c, _) in enumerate(messages):
            receive = int(t * 1e9)
            if i == 10:
                j = joint_state(t, 'drum', math.nan)
            if i == 20:
                c = image(t, np.zeros((2, 3), dtype=np.uint8))          # 2 rows, not 6
            if i == 30:
                writer.write(js, receive, b'\x00\x01\x00\x00\x07')      # truncated CDR
                continue
            writer.write(js, receive, STORE.serialize_cdr(j, JS))
            writer.write(im, receive + 1, STORE.serialize_cdr(c, IMAGE))
    report, _ = replay_bag(path, config=CONFIG)
    counters = report['winches'][0]['counters']
    assert counters['bad_joint_states'] == 1
    assert counters['bad_color_readings'] == 1
    assert counters['undecodable'] == 1
    assert counters['joint_states'] == len(messages) - 1


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_replay_command_in_process(mcap_bag, tmp_path, capsys, storage):
    out = tmp_path / 'out'
    plot = tmp_path / 'errors.png'
    assert main(['replay', str(mcap_bag), '--json', '--out', str(out), '--storage', storage,
                 '--plot', str(plot), '--config', 'paper29']) == 0
    report = json.loads(capsys.readouterr().out)
    [winch] = report['winches']
    assert set(winch) >= {'namespace', 'samples', 'rms', 'p99', 'max', 'initialized_at'}
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with BagReader(out) as bag:
        assert bag.storage == storage
        assert bag.topics['/w1/cable_length'].count == winch['samples']
    assert main(['replay', str(mcap_bag)]) == 0
    table = capsys.readouterr().out
    assert '/w1' in table and 'rms mm' in table


def test_replay_command_errors(mcap_bag, tmp_path, capsys):
    data = next(p for p in mcap_bag.iterdir() if p.suffix == '.mcap')
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'metadata.yaml').write_text((mcap_bag / 'metadata.yaml').read_text())
    (broken / data.name).write_bytes(data.read_bytes()[:data.stat().st_size // 3])
    assert main(['replay', str(broken)]) == 2
    err = capsys.readouterr().err
    assert str(broken) in err and 'truncated' in err
    assert main(['replay', str(mcap_bag), '--winch', '/w9']) == 2
    assert "--winch" in capsys.readouterr().err
    assert main(['replay', str(mcap_bag), '--config', '/w9=paper29']) == 2
    assert '/w9' in capsys.readouterr().err
    assert main(['replay', str(mcap_bag), '--initial-length', '-3']) == 2
    assert '--initial-length' in capsys.readouterr().err
    assert main(['replay', str(tmp_path / 'none')]) == 2
    assert 'no such bag' in capsys.readouterr().err
    # options go through the node's parameter table, as a parameters file does
    assert main(['replay', str(mcap_bag), '--max-skew', '50']) == 2
    assert 'max_skew' in capsys.readouterr().err
    with pytest.raises(BagCorruptError):
        replay_bag(broken, config=CONFIG)


def test_initial_length_by_hand_starts_tracking_at_once(mcap_bag):
    truth0 = sim_messages(seconds=1 / RATE)[0][3].position[0]
    report, runs = replay_bag(mcap_bag, [WinchSetup('/w1', CONFIG, initial_length=truth0)])
    assert report['winches'][0]['initialized_at'] == 0.0
    assert abs(runs[0].lengths[0] - truth0) < 0.01


def test_params_file_gives_the_node_settings(mcap_bag, tmp_path, capsys):
    import yaml
    from cable_vernier.core.estimator import EstimatorParams
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'diagnostics_period': 0.5}},   # node-only: ignored
        '/w1/winch_estimator': {'ros__parameters': {
            'cable_name': 'c1', 'estimator': {'event_sigma': 0.004, 'coiled_at_zero': 0.0}}}}))
    out = tmp_path / 'out'
    assert main(['replay', str(mcap_bag), '--params', str(params), '--json',
                 '--out', str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    expected, runs = replay_bag(mcap_bag, [WinchSetup(
        '/w1', CONFIG, cable_name='c1', params=EstimatorParams(event_sigma=0.004))])
    default, default_runs = replay_bag(mcap_bag, config=CONFIG)
    assert report['winches'][0]['rms'] == expected['winches'][0]['rms']
    assert runs[0].lengths != default_runs[0].lengths   # the setting took effect
    with BagReader(out) as bag:
        names = {tuple(m.name) for _, _, m in bag.messages(['/w1/cable_length'])}
    assert names == {('c1',)}
    params.write_text(yaml.safe_dump({'winch_estimator': {'ros__parameters': {
        'estimator': {'no_such_thing': 1.0}}}}))
    assert main(['replay', str(mcap_bag), '--params', str(params)]) == 2
    assert 'estimator.no_such_thing' in capsys.readouterr().err
    # A node parameter the old replay ignored, and one the node does not have at all.
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'rate': 200.0}},
                                      'winch_estimator': {'ros__parameters': {
                                          'estimator': {'shift_alarm': 0.0}}}}))
    assert main(['replay', str(mcap_bag), '--params', str(params), '--json']) == 0
    capsys.readouterr()
    params.write_text(yaml.safe_dump({'winch_estimator': {'ros__parameters': {
        'rate': 200.0}}}))
    assert main(['replay', str(mcap_bag), '--params', str(params)]) == 2
    assert 'rate: not a parameter of winch_estimator' in capsys.readouterr().err


def test_shared_joint_states_with_a_drum_joint_per_winch(tmp_path, capsys):
    """A robot's /joint_states carrying both drums (not remapped per winch): each winch takes
    its joint (drum_joint per namespace from the params file) and gets the lengths it gets
    from a bag of its own."""
    import yaml
    single = {}
    for k, ns in enumerate(('/w1', '/w2')):
        single[ns] = write_bag(tmp_path / f'single{k}', winches=(ns,), truth=False,
                               first_seed=1 + k)
    path = tmp_path / 'shared'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        js = writer.add_connection('/joint_states', JS, typestore=STORE)
        colour = {ns: writer.add_connection(f'{ns}/color_readings', IMAGE, typestore=STORE)
                  for ns in single}
        one, two = sim_messages(seed=1), sim_messages(seed=2)
        for (t, js1, im1, _), (_, js2, im2, _) in zip(one, two):
            both = T[JS](header=js1.header, name=['drum1', 'drum2'],
                         position=np.array([js1.position[0], js2.position[0]]),
                         velocity=np.zeros(2), effort=np.zeros(2))
            receive = int(round(t * 1e9))
            writer.write(js, receive, STORE.serialize_cdr(both, JS))
            writer.write(colour['/w1'], receive + 1, STORE.serialize_cdr(im1, IMAGE))
            writer.write(colour['/w2'], receive + 2, STORE.serialize_cdr(im2, IMAGE))
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({
        '/w1/winch_estimator': {'ros__parameters': {'drum_joint': 'drum1'}},
        '/w2/winch_estimator': {'ros__parameters': {'drum_joint': 'drum2'}}}))
    out = tmp_path / 'out'
    assert main(['replay', str(path), '--params', str(params), '--json',
                 '--out', str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [w['namespace'] for w in report['winches']] == ['/w1', '/w2']
    for ns, bag in single.items():
        _, [alone] = replay_bag(bag, config=CONFIG)
        with BagReader(out) as reader:
            shared = [m.position[0] for _, _, m in reader.messages([f'{ns}/cable_length'])]
        assert shared == alone.lengths and shared


BAD_INPUTS = ('bad_joint_states', 'bad_color_readings', 'undecodable', 'unread',
              'stamp_backwards', 'stamp_late')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_damaged_bytes_give_a_bag_error_or_counted_bad_input_never_a_crash(tmp_path, storage):
    """Random byte ranges of the storage file overwritten. Per damaged bag, one of: a BagError
    naming the bag; bad inputs counted and the last one named; or, with nothing counted, every
    input read (the damage missed them, or changed a number in one: a colour byte, a truth
    value, which no storage format here can tell). Never another exception,
    and every length stays within 10 mm of the bag's true_cable_length (the clean replay's
    max error is about 3 mm)."""
    from cable_vernier.bag.errors import BagError
    clean = write_bag(tmp_path / 'clean', storage)
    reference, clean_runs = replay_bag(clean, config=CONFIG)
    assert reference['winches'][0]['max'] < 0.005 and reference['winches'][0]['samples'] > 1000
    storage_file = next(p for p in clean.iterdir() if p.suffix in ('.mcap', '.db3'))
    original = storage_file.read_bytes()
    rng = np.random.default_rng(7)
    outcomes = []
    for case in range(12):
        damaged = tmp_path / f'damaged{case}'
        damaged.mkdir()
        (damaged / 'metadata.yaml').write_text((clean / 'metadata.yaml').read_text())
        raw = bytearray(original)
        start = int(rng.integers(0, len(raw) - 64))
        length = int(rng.integers(1, 64))
        raw[start:start + length] = rng.integers(0, 256, size=length, dtype=np.uint8).tobytes()
        (damaged / storage_file.name).write_bytes(bytes(raw))
        try:
            report, runs = replay_bag(damaged, config=CONFIG)
        except BagError as exc:
            assert str(damaged) in str(exc)
            outcomes.append('error')
            continue
        w = report['winches'][0]
        assert w['max'] is None or w['max'] < 0.01, (case, w)
        if any(w['counters'][k] for k in BAD_INPUTS):
            assert w['last_bad_input'], (case, w)
            outcomes.append('counted')
        else:   # every input read: the damage missed them, or changed a number in one
            for key in ('joint_states', 'color_readings'):
                assert w['counters'][key] == reference['winches'][0]['counters'][key], case
            outcomes.append('unharmed' if runs[0].lengths == clean_runs[0].lengths
                            else 'number changed')
    # the cases exercise what they should (fixed seed): damage that is counted, at least
    assert outcomes.count('counted') >= 4, outcomes


def test_truth_stamps_stepping_back_are_left_out_and_reported(tmp_path, capsys):
    """A second run recorded on top of the first (its clock stepped back 3 s, another cable
    length): the estimator rejects its inputs as going backwards, so the lengths are the
    first run's and right; the truth is read with the same rule, the samples left out are
    counted, and the command warns."""
    first = sim_messages(seed=1)
    second = sim_messages(seed=2, seconds=2.9, velocity=12.0, start=first[-1][0] - 3.0)
    path = tmp_path / 'restarted'
    with Writer(path, version=9, storage_plugin=PLUGINS['mcap']) as writer:
        conns = {name: writer.add_connection(f'/w1/{name}', msgtype, typestore=STORE)
                 for name, msgtype in (('joint_states', JS), ('color_readings', IMAGE),
                                       ('true_cable_length', JS))}
        receive = 0
        for t, js, im, tr in first + second:
            receive += 2_000_000
            for k, (name, msg, msgtype) in enumerate((('joint_states', js, JS),
                                                      ('color_readings', im, IMAGE),
                                                      ('true_cable_length', tr, JS))):
                writer.write(conns[name], receive + k, STORE.serialize_cdr(msg, msgtype))
    report, runs = replay_bag(path, config=CONFIG)
    w = report['winches'][0]
    assert w['counters']['stamp_backwards'] == 2 * len(second)
    assert w['samples'] > 1000 and runs[0].lengths == [x for _, x in direct_lengths()]
    assert w['truth_backwards'] == len(second)
    assert w['max'] < 0.005          # the lengths are right; two runs' truths made ~1 m
    assert main(['replay', str(path)]) == 0
    out = capsys.readouterr().out
    assert f'warning: {len(second)} true_cable_length samples' in out


def test_replay_runs_without_rclpy(mcap_bag):
    """Replay and bag info (their modules, the command modules) load no rclpy at all."""
    import subprocess
    import sys
    code = ('import argparse, sys\n'
            'from cable_vernier.commands import bag, replay\n'
            'for module, argv in ((replay, [%r, "--json"]), (bag, ["info", %r])):\n'
            '    parser = argparse.ArgumentParser()\n'
            '    module.add_arguments(parser)\n'
            '    assert module.run(parser.parse_args(argv)) == 0\n'
            'assert not [m for m in sys.modules if m.startswith("rclpy")], "rclpy loaded"\n'
            % (str(mcap_bag), str(mcap_bag)))
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr


def test_replay_compares_with_the_recorded_cable_length(mcap_bag, tmp_path):
    """A bag that also holds the live node's cable_length: replay says whether it gives the
    same lengths, and how far apart they are (comparing estimator versions)."""
    _, [first] = replay_bag(mcap_bag, config=CONFIG)
    assert first.recorded_topic is None
    path = tmp_path / 'with_lengths'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        with BagReader(mcap_bag) as bag:
            conns = {t: writer.add_connection(t, i.msgtype, typestore=STORE)
                     for t, i in bag.topics.items()}
            for topic, _, timestamp, data in bag.raw_messages():
                writer.write(conns[topic], timestamp, data)
        out = writer.add_connection('/w1/cable_length', JS, typestore=STORE)
        for k, (ns, value) in enumerate(zip(first.length_ns, first.lengths)):
            shifted = value + (0.001 if k == 10 else 0.0)   # one sample off by 1 mm
            msg = joint_state(ns / 1e9, 'cable', shifted)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
            writer.write(out, ns + 5_000_000, STORE.serialize_cdr(msg, JS))
    report, _ = replay_bag(path, config=CONFIG)
    recorded = report['winches'][0]['recorded']
    assert recorded['samples'] == recorded['matched'] == len(first.lengths)
    assert not recorded['identical']
    assert recorded['max_difference'] == pytest.approx(0.001, abs=1e-9)
