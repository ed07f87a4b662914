"""Block replay against per-message replay on bags whose messages arrive with jitter:
within-stream reordering (backwards stamps), late inputs with a small max_skew, colour
clocks offset from the encoder's, a pause, bad messages, both storages. Outputs must be the
same message for message (several inputs released by one message give one vernier_events
message, as the node sends them)."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from cable_vernier.bag.io import BagReader, BagWriter
from cable_vernier.bag.replay import Replay, WinchSetup
from cable_vernier.bag.replay_blocks import BlockReplay
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from test_bag_replay_blocks import bad_message, CONFIG, IMAGE, image, joint_state, JS, STORE


def jittery_bag(path, seed, storage, seconds=6.0):
    rng = np.random.default_rng(seed)
    sim = WinchSimulator(CONFIG, SimScenario.from_mapping(
        {'initial_length': 30.0, 'sensors': {'misread': 0.03, 'spurious': 0.01}}, CONFIG),
        seed=seed)
    offset = float(rng.choice([0.0, 2e-4, -3e-4]))
    rate = float(rng.choice([250.0, 500.0, 1000.0]))
    records = []
    with Writer(path, version=9, storage_plugin=storage) as writer:
        js = writer.add_connection('/w/joint_states', JS, typestore=STORE)
        im = writer.add_connection('/w/color_readings', IMAGE, typestore=STORE)
        n = int(seconds * rate)
        for k in range(n):
            s = sim.step(1 / rate, -12.0 if (k // int(rate * 1.3)) % 4 else 10.0)
            t = 10.0 + s.stamp + (0.4 if k > n * 0.7 else 0.0)
            receive = int(t * 1e9) + int(rng.integers(0, 3_000_000))
            records.append((receive, js, STORE.serialize_cdr(
                joint_state(t, ['drum'], [s.angle]), JS)))
            records.append((receive + int(rng.integers(-2_000_000, 2_000_000)), im,
                            STORE.serialize_cdr(image(t + offset, s.rgb), IMAGE)))
            if rng.random() < 0.01:
                name, msg, msgtype = bad_message(rng, t, s)
                if name in ('joint_states', 'color_readings'):
                    records.append((receive + 5, js if name == 'joint_states' else im,
                                    msg if isinstance(msg, bytes)
                                    else STORE.serialize_cdr(msg, msgtype)))
        records.sort(key=lambda r: r[0])
        for receive, conn, data in records:
            writer.write(conn, receive, data)
    return path


def replay(path, out, per_message, block, skew):
    writer = BagWriter(out, 'mcap').open()
    try:
        with BagReader(path) as bag:
            run = Replay(bag, [WinchSetup('/w', CONFIG, max_skew=skew)], writer,
                         per_message=per_message)
            report = run.run() if per_message else BlockReplay(run, block).run()
    finally:
        writer.close()
    with BagReader(out) as bag:
        written = [(t, s, bytes(d)) for t, _, s, d in bag.raw_messages()]
    w = run.winches[0]
    return report, written, (w.stamps, w.lengths, w.length_ns)


@pytest.mark.parametrize('seed,storage,skew,block', [
    (14, StoragePlugin.SQLITE3, 0.002, 8192), (1, StoragePlugin.MCAP, 0.002, 500),
    (4, StoragePlugin.MCAP, 0.002, 37), (10, StoragePlugin.SQLITE3, 0.02, 61)])
def test_jittery_arrivals(tmp_path, seed, storage, skew, block):
    path = jittery_bag(tmp_path / 'bag', seed, storage)
    expected = replay(path, tmp_path / 'a', True, block, skew)
    got = replay(path, tmp_path / 'b', False, block, skew)
    counters = expected[0]['winches'][0]['counters']
    assert counters['stamp_backwards'] and counters['undecodable']
    assert counters['stamp_late'] or skew > 0.002
    assert expected[0]['winches'][0]['samples'] > 200
    assert got[0] == expected[0]
    assert got[2] == expected[2]
    assert got[1] == expected[1]
    shutil.rmtree(tmp_path / 'a')
