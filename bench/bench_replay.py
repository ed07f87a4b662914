"""Benchmark: offline replay speed as a multiple of real time, one winch at 1 kHz encoder and
1 kHz colour readings, side by side with a bare read-and-deserialize loop over the same bag.

The bag (MCAP, and the same in sqlite3) is built with rosbags directly from the core
simulator: the drum coils at 12 rad/s for DURATION s, so the estimator initializes and then
tracks. Timed on the same bag in the same run (best of REPEATS):

- read_deserialize: every message read and deserialized with rosbags, nothing else (the
  baseline: a bare rosbags loop);
- read_only: every message read with rosbags, not deserialized (the floor of bag reading);
- read_decode: read with rosbags and decoded with the decoders replay uses
  (``BagReader.decoder``: the fast JointState / Image path, rosbags for anything else);
- read_blocks: every message read with rosbags in blocks, the way replay reads (the floor
  of replay's reading);
- replay: ``cable_vernier.bag.replay`` without an output bag (messages read in blocks, each
  topic's layouts decoded and converted as arrays, then every message through the node's
  WinchPipeline one by one; error statistics);
- replay_out: the same, writing cable_length, vernier_events and /diagnostics into a bag;
- pipeline_only: the node's WinchPipeline (conversions, StampOrder, estimator) fed the already
  deserialized messages (no bag reading);
- estimator_only: the core estimator fed the already converted inputs one by one (no bag);
- estimator_feed: the same inputs through LengthEstimator.feed (a driver loop over the
  per-input calls), with the time spent inside the identification filter
  (core.initialization) measured on its own.

``time_per_message_us`` splits the replay's time (mcap, no output bag): reading (read_blocks),
the identification filter, and the rest (decoding, conversions, order, estimator, stats);
beside it the estimator alone and the pipeline alone, per input.

Prints one JSON object; speeds are bag seconds per wall second (target: replay >= 100).
Repeats: BENCH_REPLAY_REPEATS (default 5); the load average is printed before and after.
BENCH_REPLAY_CLOCK=process times with the process's CPU time (``time.process_time``) instead of
the wall clock: on a shared machine under load, the wall clock measures the other jobs too.
"""
import json
import os
import platform
import shutil
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import get_typestore, Stores  # noqa: E402

from cable_vernier.bag.io import BagReader  # noqa: E402
from cable_vernier.core import initialization  # noqa: E402
from cable_vernier.bag.replay import replay_bag  # noqa: E402
from cable_vernier.config_file import load_config  # noqa: E402
from cable_vernier.core.estimator import LengthEstimator  # noqa: E402
from cable_vernier.core.simulator import SimScenario, WinchSimulator  # noqa: E402
from cable_vernier.pipeline.conversions import (  # noqa: E402
    image_to_readings, joint_state_to_angle)
from cable_vernier.pipeline.winch import WinchPipeline  # noqa: E402

RATE = 1000.0
DURATION = 20.0
VELOCITY = -12.0      # rad/s, coiling
REPEATS = int(os.environ.get('BENCH_REPLAY_REPEATS', '5'))
CLOCK_NAME = 'process' if os.environ.get('BENCH_REPLAY_CLOCK') == 'process' else 'wall'
CLOCK = time.process_time if CLOCK_NAME == 'process' else time.perf_counter
STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
JS = 'sensor_msgs/msg/JointState'
IMAGE = 'sensor_msgs/msg/Image'


def stamp(t):
    ns = int(round(t * 1e9))
    return T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def build_bag(path, storage, config):
    sim = WinchSimulator(config, SimScenario(), seed=1)
    with Writer(path, version=9, storage_plugin=storage) as writer:
        js = writer.add_connection('/winch1/joint_states', JS, typestore=STORE)
        im = writer.add_connection('/winch1/color_readings', IMAGE, typestore=STORE)
        for _ in range(int(DURATION * RATE)):
            s = sim.step(1.0 / RATE, VELOCITY)
            t = 1000.0 + s.stamp
            received = int(round(t * 1e9)) + 200_000
            header = T['std_msgs/msg/Header'](stamp=stamp(t), frame_id='')
            writer.write(js, received, STORE.serialize_cdr(T[JS](
                header=header, name=['drum'], position=np.array([s.angle]),
                velocity=np.array([0.0]), effort=np.array([0.0])), JS))
            writer.write(im, received + 50_000, STORE.serialize_cdr(T[IMAGE](
                header=T['std_msgs/msg/Header'](stamp=stamp(t), frame_id='mast'),
                height=s.rgb.shape[0], width=1, encoding='rgb8', is_bigendian=0, step=3,
                data=s.rgb.reshape(-1).copy()), IMAGE))


def timing(key, seconds):
    """{key_s, key_x_realtime} of a time measured on the DURATION s bag."""
    return {f'{key}_s': round(seconds, 4), f'{key}_x_realtime': round(DURATION / seconds, 1)}


def best(fn):
    times = []
    result = None
    for _ in range(REPEATS):
        start = CLOCK()
        result = fn()
        times.append(CLOCK() - start)
    return min(times), result


def read_deserialize(path):
    count = 0
    with Reader(path) as reader:
        for connection, _, data in reader.messages():
            STORE.deserialize_cdr(data, connection.msgtype)
            count += 1
    return count


def read_only(path):
    count = 0
    with Reader(path) as reader:
        for _ in reader.messages():
            count += 1
    return count


def read_decode(path):
    count = 0
    with BagReader(path) as bag:
        decoders = {}
        for topic, msgtype, _, data in bag.raw_messages():
            decode = decoders.get(topic)
            if decode is None:
                decode = decoders[topic] = bag.decoder(topic, msgtype)
            decode(data)
            count += 1
    return count


def read_blocks(path):
    count = 0
    with BagReader(path) as bag:
        for _, times, _ in bag.raw_columns(list(bag.topics), 8192):
            count += len(times)
    return count


def feed_arrays(inputs):
    kinds = np.array([k for k, _, _ in inputs], dtype=np.int8)
    stamps = np.array([t for _, t, _ in inputs])
    angles = np.array([v if k == 0 else 0.0 for k, _, v in inputs])
    rows = np.array([v for k, _, v in inputs if k == 1])
    refs = np.zeros(len(inputs), dtype=np.int64)
    refs[kinds == 0] = np.flatnonzero(kinds == 0)
    refs[kinds == 1] = np.arange(int(np.count_nonzero(kinds == 1)))
    return kinds, stamps, refs, angles, rows


def estimator_feed(config, arrays):
    est = LengthEstimator(config)
    return len(est.feed(*arrays).index)


class FilterClock:
    """Time spent inside the identification filter's on_odometry / on_event."""

    def __init__(self):
        self.seconds = 0.0
        self.saved = {}

    def __enter__(self):
        for name in ('on_odometry', 'on_event'):
            original = getattr(initialization.RobustFilter, name)
            self.saved[name] = original

            def timed(filt, *args, _original=original):
                start = CLOCK()
                try:
                    return _original(filt, *args)
                finally:
                    self.seconds += CLOCK() - start
            setattr(initialization.RobustFilter, name, timed)
        return self

    def __exit__(self, *exc):
        for name, original in self.saved.items():
            setattr(initialization.RobustFilter, name, original)


def estimator_only(config, inputs):
    est = LengthEstimator(config)
    lengths = 0
    for kind, stamp_s, value in inputs:
        if kind == 0:
            lengths += est.on_encoder(stamp_s, value) is not None
        else:
            est.on_colours(stamp_s, value)
        est.pop_events()
    return lengths


def deserialized(path):
    with Reader(path) as reader:
        return [(connection.msgtype == JS, STORE.deserialize_cdr(data, connection.msgtype))
                for connection, _, data in reader.messages()]


def pipeline_only(config, messages):
    pipeline = WinchPipeline(config)
    lengths = 0
    for is_joint, msg in messages:
        out = pipeline.on_joint_state(msg) if is_joint else pipeline.on_color_readings(msg)
        lengths += len(out.lengths)
    return lengths + len(pipeline.flush().lengths)


def converted_inputs(path, sensors):
    inputs = []
    with Reader(path) as reader:
        for connection, _, data in reader.messages():
            msg = STORE.deserialize_cdr(data, connection.msgtype)
            if connection.msgtype == JS:
                t, angle = joint_state_to_angle(msg, 'drum')
                inputs.append((0, t, angle))
            else:
                t, readings = image_to_readings(msg, sensors)
                inputs.append((1, t, readings))
    inputs.sort(key=lambda i: (i[1], i[0]))
    return inputs


def main():
    progress = sys.stderr
    config = load_config('paper29')
    work = tempfile.mkdtemp(prefix='bench_replay_')
    try:
        result = {'benchmark': 'replay', 'python': platform.python_version(),
                  'load_average_before': [round(v, 2) for v in os.getloadavg()],
                  'machine': platform.machine(), 'cpus': os.cpu_count(),
                  'encoder_rate': RATE, 'colour_rate': RATE, 'bag_seconds': DURATION,
                  'messages': int(2 * DURATION * RATE), 'repeats': REPEATS, 'clock': CLOCK_NAME,
                  'storages': {}}
        for name, plugin in (('mcap', StoragePlugin.MCAP), ('sqlite3', StoragePlugin.SQLITE3)):
            path = os.path.join(work, f'bag_{name}')
            build_bag(path, plugin, config)
            bare, count = best(lambda: read_deserialize(path))
            raw_read, _ = best(lambda: read_only(path))
            decoded, _ = best(lambda: read_decode(path))
            blocks, _ = best(lambda: read_blocks(path))
            full, (report, _) = best(lambda: replay_bag(path, config=config,
                                                        keep_samples=False))
            out = os.path.join(work, f'out_{name}')

            def with_output():
                shutil.rmtree(out, ignore_errors=True)
                return replay_bag(path, config=config, out=out, keep_samples=False)
            full_out, (out_report, _) = best(with_output)
            winch = report['winches'][0]
            assert report == out_report   # the output bag changes nothing
            entry = {}
            for key, seconds in (('read_deserialize', bare), ('read_only', raw_read),
                                 ('read_decode', decoded), ('replay', full),
                                 ('replay_out', full_out), ('read_blocks', blocks)):
                entry.update(timing(key, seconds))
            entry.update({
                'replay_vs_bare_time': round(full / bare, 2),
                'messages_read': count, 'lengths': winch['samples'],
                'initialized_at': winch['initialized_at'],
            })
            result['storages'][name] = entry
            print(f'bench_replay {name}: bare {DURATION / bare:.1f}x, read+decode '
                  f'{DURATION / decoded:.1f}x, replay {DURATION / full:.1f}x, with output '
                  f'{DURATION / full_out:.1f}x real time', file=progress)
        messages = deserialized(os.path.join(work, 'bag_mcap'))
        piped, _ = best(lambda: pipeline_only(config, messages))
        result.update(timing('pipeline_only', piped))
        inputs = converted_inputs(os.path.join(work, 'bag_mcap'), config.mast.sensors)
        core, lengths = best(lambda: estimator_only(config, inputs))
        result.update(timing('estimator_only', core))
        arrays = feed_arrays(inputs)
        fed, fed_lengths = best(lambda: estimator_feed(config, arrays))
        assert fed_lengths == lengths
        with FilterClock() as clock:
            estimator_feed(config, arrays)
        result.update(timing('estimator_feed', fed))
        result['identification_filter_s'] = round(clock.seconds, 4)
        messages_count = result['messages']
        mcap = result['storages']['mcap']
        rest = mcap['replay_s'] - mcap['read_blocks_s'] - clock.seconds
        result['time_per_message_us'] = {
            'replay': round(mcap['replay_s'] / messages_count * 1e6, 2),
            'reading': round(mcap['read_blocks_s'] / messages_count * 1e6, 2),
            'identification_filter': round(clock.seconds / messages_count * 1e6, 2),
            'estimator_per_input': round(core / messages_count * 1e6, 2),
            'pipeline_per_input': round(piped / messages_count * 1e6, 2),
            'rest': round(rest / messages_count * 1e6, 2),
            'budget_for_100x': round(DURATION / 100 / messages_count * 1e6, 2)}
        for entry in result['storages'].values():
            entry['replay_vs_estimator_time'] = round(entry['replay_s'] / core, 2)
        result['target_x_realtime'] = 100
        result['target_met'] = result['storages']['mcap']['replay_x_realtime'] >= 100
        result['load_average_after'] = [round(v, 2) for v in os.getloadavg()]
        print(json.dumps(result, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
    main()
