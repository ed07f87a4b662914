"""Replay's memory stays bounded however long the bag: its figures are computed as it goes
(``cable_vernier.bag.replay_stats``), and what they hold between blocks stays within a few
blocks' samples, while the figures equal those computed on the whole arrays (RMS and max to
rounding, p99 within the histogram's stated resolution)."""
import functools
import math
import re

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from cable_vernier.bag.io import BagReader
from cable_vernier.bag.replay import Replay, SamplesNotKept, WinchSetup
from cable_vernier.bag.replay_stats import (ErrorHistogram, RecordedMatch, RESOLUTION,
                                            TruthMatch, WINDOW)
from cable_vernier.config_file import load_config
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from test_bag_replay import joint_state, stamp  # the same messages

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
JS = 'sensor_msgs/msg/JointState'
IMAGE = 'sensor_msgs/msg/Image'
CONFIG = load_config('paper29')
RATE = 250.0
SECONDS = 70.0
STEP_BACK_AT = 40.0     # s: the truth's clock steps back 2 s for 1 s of samples


@functools.lru_cache(maxsize=None)
def sim_records(truth_delay):
    """(receive ns, topic, CDR) of one winch coiling 6 m, then on a sinusoid, for SECONDS.
    The truth is received ``truth_delay`` s after the inputs (the lengths wait for it), and
    for one second its stamps step back 2 s."""
    sim = WinchSimulator(CONFIG, SimScenario(), seed=3)
    records = []
    for k in range(int(SECONDS * RATE)):
        t_run = k / RATE
        v = -12.0 if t_run < 6.0 else 8.0 * math.sin(2 * math.pi * (t_run - 6.0) / 8.0)
        s = sim.step(1.0 / RATE, v)
        t = 100.0 + s.stamp
        receive = int(round(t * 1e9)) + 300_000
        records.append((receive, 'joint_states',
                        STORE.serialize_cdr(joint_state(t, 'drum', s.angle), JS)))
        image = T[IMAGE](header=T['std_msgs/msg/Header'](stamp=stamp(t), frame_id='mast'),
                         height=s.rgb.shape[0], width=1, encoding='rgb8', is_bigendian=0,
                         step=3, data=s.rgb.reshape(-1).copy())
        records.append((receive + 1000, 'color_readings', STORE.serialize_cdr(image, IMAGE)))
        t_truth = t - 2.0 if STEP_BACK_AT <= t_run < STEP_BACK_AT + 1.0 else t
        records.append((receive + int(truth_delay * 1e9), 'true_cable_length',
                        STORE.serialize_cdr(joint_state(t_truth, 'cable', s.true_length), JS)))
    return records


def write_long_bag(path, recorded=None, truth_delay=0.04):
    """``sim_records`` as a bag; ``recorded``: (stamp ns, value) written as the winch's
    cable_length, 30 ms late."""
    records = list(sim_records(truth_delay))
    for ns, value in recorded or []:
        msg = joint_state(0.0, 'cable', value)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        records.append((ns + 30_000_000, 'cable_length', STORE.serialize_cdr(msg, JS)))
    records.sort(key=lambda r: r[0])
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {name: writer.add_connection(f'/w1/{name}', IMAGE if name == 'color_readings'
                                             else JS, typestore=STORE)
                 for name in ('joint_states', 'color_readings', 'true_cable_length')
                 + (('cable_length',) if recorded is not None else ())}
        for receive, name, data in records:
            writer.write(conns[name], receive, data)
    return path


def full_array_figures(stamps, lengths, truth_stamps, truth):
    """The figures on the whole arrays: the truth forward only, interpolated at every
    length's stamp inside its span."""
    ts = np.asarray(truth_stamps)
    forward = ts >= np.concatenate(([-math.inf], np.maximum.accumulate(ts)[:-1]))
    ts, tv = ts[forward], np.asarray(truth)[forward]
    t, v = np.asarray(stamps), np.asarray(lengths)
    inside = (t >= ts[0]) & (t <= ts[-1])
    errors = np.abs(v[inside] - np.interp(t[inside], ts, tv))
    return {'compared': errors.size, 'rms': math.sqrt(np.mean(errors ** 2)),
            'p99': np.percentile(errors, 99), 'max': errors.max()}


@pytest.fixture(scope='module')
def long_bag(tmp_path_factory):
    return write_long_bag(tmp_path_factory.mktemp('long') / 'long')


def replay(path, keep_samples, block):
    with BagReader(path) as bag:
        run = Replay(bag, [WinchSetup('/w1', CONFIG)], keep_samples=keep_samples, block=block)
        report = run.run()
    return report['winches'][0], run.winches[0]


def test_memory_stays_bounded_and_figures_equal_the_full_arrays(long_bag):
    block = 512
    kept, full = replay(long_bag, True, block)
    streamed, run = replay(long_bag, False, block)
    # The whole-array reference, from the kept samples of the same replay.
    reference = full_array_figures(full.stamps, full.lengths, full.truth_stamps, full.truth)
    assert streamed['samples'] == kept['samples'] == len(full.lengths) > 0.8 * SECONDS * RATE
    assert streamed['compared'] == reference['compared'] > 0.8 * SECONDS * RATE
    assert streamed['rms'] == pytest.approx(reference['rms'], rel=1e-12)
    assert streamed['max'] == reference['max']
    assert streamed['p99'] == pytest.approx(reference['p99'], rel=RESOLUTION)
    assert streamed['truth_backwards'] == int(RATE) and streamed['truth_window_missed'] == 0
    assert {k: v for k, v in streamed.items() if k != 'counters'} == \
        {k: v for k, v in kept.items() if k != 'counters'}
    # What replay held for the figures: samples waiting to go in (a block's worth: 512,
    # plus one block of the bag) and, at most, the lengths of the second the truth stepped
    # back (they wait for a truth stamped after them), nowhere near the bag's 17,500 lengths
    # and 17,500 truth samples.
    assert 0 < run.peak_retained <= 2 * block + RATE
    assert run.retained <= 2 * RATE * 0.05 + 4        # at the end: the truth's bracket
    with pytest.raises(SamplesNotKept, match='keep_samples'):
        run.lengths


def test_recorded_comparison_streams_with_a_lagging_recorder(long_bag, tmp_path):
    """The bag also holds the live node's cable_length, stored 30 ms after its inputs; one
    sample off by 1 mm, the first 100 missing: the stamps in common, the largest difference
    and the verdict are those of the whole sequences, with about a block held."""
    _, full = replay(long_bag, True, 512)
    recorded = list(zip(full.length_ns, full.lengths))
    recorded[5000] = (recorded[5000][0], recorded[5000][1] + 0.001)
    path = write_long_bag(tmp_path / 'with_lengths', recorded[100:])
    for block in (512, 100_000):
        report, run = replay(path, False, block)
        assert report['recorded'] == {'topic': '/w1/cable_length',
                                      'samples': len(recorded) - 100,
                                      'matched': len(recorded) - 100, 'identical': False,
                                      'max_difference': pytest.approx(0.001, abs=1e-9)}
        if block == 512:
            assert run.peak_retained <= 2 * 512 + RATE
    exact = write_long_bag(tmp_path / 'same', list(zip(full.length_ns, full.lengths)))
    report, run = replay(exact, False, 512)
    assert report['recorded']['identical'] and report['recorded']['max_difference'] == 0.0
    assert run.peak_retained <= 2 * 512 + RATE


def test_histogram_percentiles_within_the_stated_resolution():
    rng = np.random.default_rng(5)
    values = np.concatenate([np.abs(rng.normal(0, 0.005, 20_000)),   # mm errors
                             rng.uniform(1.0, 3.0, 30),               # whole marks off
                             [0.0, 1e-12, 2.0 ** -30, 2.0 ** -3, 2000.0]])
    rng.shuffle(values)
    h = ErrorHistogram()
    for part in np.array_split(values, 37):
        h.add(part)
    assert h.count == values.size
    assert h.rms == pytest.approx(math.sqrt(np.mean(values ** 2)), rel=1e-12)
    assert (h.min, h.max) == (values.min(), values.max())
    for q in (0.0, 1.0, 50.0, 90.0, 99.0, 99.9, 99.99, 100.0):
        exact = np.percentile(values, q)
        assert abs(h.percentile(q) - exact) <= RESOLUTION * exact + 2.0 ** -31, q
    # one value; two: exact (the min and the max are kept exactly)
    one = ErrorHistogram()
    one.add(np.array([0.0123]))
    assert one.percentile(99.0) == 0.0123
    one.add(np.array([0.02]))
    assert one.percentile(50.0) == np.percentile([0.0123, 0.02], 50.0)
    assert ErrorHistogram().percentile(99.0) is None and ErrorHistogram().rms is None


def test_truth_match_keeps_a_bounded_window_whatever_the_blocks():
    """Lengths at 1 kHz against a truth at 100 Hz, fed in blocks of random sizes with the
    truth lagging: the errors are np.interp's on the whole arrays; what is held stays near
    the lag. A truth that stops: the lengths wait WINDOW s at most, counted as missed."""
    rng = np.random.default_rng(2)
    t = 10.0 + np.arange(200_000) * 1e-3
    lengths = 20.0 + np.sin(t) + rng.normal(0, 0.002, t.size)
    ts = 10.0 + np.arange(20_000) * 1e-2
    tv = 20.0 + np.sin(ts)
    match = TruthMatch()
    i = j = 0
    peak = 0
    while i < t.size or j < ts.size:
        n = int(rng.integers(1, 3000))
        lag = int(rng.integers(0, 30))
        i2 = min(t.size, i + n)
        j2 = min(ts.size, max(j, (i2 - 1) // 10 - lag))
        if i2 == t.size:
            j2 = ts.size
        match.update(ts[j:j2].tolist(), tv[j:j2].tolist(), t[i:i2].tolist(),
                     lengths[i:i2].tolist())
        peak = max(peak, match.retained)
        i, j = i2, j2
    inside = t <= ts[-1]
    errors = np.abs(lengths[inside] - np.interp(t[inside], ts, tv))
    figures = match.figures()
    assert figures['compared'] == errors.size and figures['max'] == errors.max()
    assert figures['rms'] == pytest.approx(math.sqrt(np.mean(errors ** 2)), rel=1e-12)
    assert figures['truth_window_missed'] == 0
    assert peak < 700        # the lag: up to 30 truth samples, 3 000 + 300 lengths
    stopped = TruthMatch()
    stopped.update(ts[:100].tolist(), tv[:100].tolist(), t[:1000].tolist(),
                   lengths[:1000].tolist())
    for k in range(1000, t.size, 1000):
        stopped.update([], [], t[k:k + 1000].tolist(), lengths[k:k + 1000].tolist())
        assert stopped.retained <= (WINDOW + 1.0) * 1000 + 100
    assert stopped.figures()['compared'] == 991     # up to the last truth sample
    assert stopped.figures()['truth_window_missed'] > 100_000


def test_recorded_match_pairs_in_order_and_by_stamp():
    ns = (10**9 + np.arange(5000) * 10**6).tolist()
    values = np.linspace(10.0, 11.0, 5000).tolist()
    same = RecordedMatch('/w1/cable_length')
    for k in range(0, 5600, 700):                 # the recorder 300 samples behind
        same.update(ns[k:k + 700], values[k:k + 700],
                    list(zip(ns[max(0, k - 300):k + 400], values[max(0, k - 300):k + 400])))
        assert same.retained <= 1000
    assert same.figures() == {'topic': '/w1/cable_length', 'samples': 5000, 'matched': 5000,
                              'identical': True, 'max_difference': 0.0}
    assert same.retained <= 1          # the newest recorded, for a repeated stamp
    gap = RecordedMatch('/w1/cable_length')
    recorded = list(zip(ns, values))
    del recorded[2000:2010]
    gap.update(ns, values, recorded)
    assert gap.figures()['matched'] == 4990 and not gap.figures()['identical']


def test_a_truth_lagging_beyond_the_window_is_counted_and_said(tmp_path, capsys):
    """The truth stored 40 s after the inputs (another recorder's clock on the receive
    times): lengths wait WINDOW s for it, no longer; those are counted, never silently left
    out, and the command warns. The ones compared are still right."""
    from cable_vernier.cli import main
    path = write_long_bag(tmp_path / 'late_truth', truth_delay=WINDOW + 10.0)
    _, full = replay(path, True, 512)
    report, run = replay(path, False, 512)
    reference = full_array_figures(full.stamps, full.lengths, full.truth_stamps, full.truth)
    missed = report['truth_window_missed']
    assert missed > 0.1 * SECONDS * RATE
    assert report['compared'] + missed == reference['compared']
    assert report['max'] <= reference['max'] and report['compared'] > 0
    assert run.peak_retained <= (WINDOW + 1.0) * RATE + 2 * 512
    assert main(['replay', str(path)]) == 0     # blocks of 8192: other lengths wait
    assert re.search(r'/w1: warning: [1-9]\d* lengths were not compared',
                     capsys.readouterr().out)
