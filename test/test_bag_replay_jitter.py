"""Replay against the node's pipeline fed message by message (rosbags' decoder) on bags
whose messages arrive with jitter: within-stream reordering (backwards stamps), late inputs
with a small max_skew, colour clocks offset from the encoder's, a pause, bad messages, both
storages: the same lengths and counters; outputs written once per message that released
them (several inputs released by one message give one vernier_events message, as the node
sends them)."""
from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from cable_vernier.bag.io import BagReader, BagWriter
from cable_vernier.bag.replay import Replay, WinchSetup
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from test_bag_replay_blocks import (bad_message, CONFIG, IMAGE, image, joint_state, JS,
                                    reference, STORE)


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


@pytest.mark.parametrize('seed,storage,skew', [
    (14, StoragePlugin.SQLITE3, 0.002), (1, StoragePlugin.MCAP, 0.002),
    (4, StoragePlugin.MCAP, 0.002), (10, StoragePlugin.SQLITE3, 0.02)])
def test_jittery_arrivals(tmp_path, seed, storage, skew):
    path = jittery_bag(tmp_path / 'bag', seed, storage)
    setups = [WinchSetup('/w', CONFIG, max_skew=skew)]
    with BagWriter(tmp_path / 'out', 'mcap') as writer, BagReader(path) as bag:
        run = Replay(bag, setups, writer)
        report = run.run()
    (lengths, counters), = reference(path, setups)
    got = report['winches'][0]['counters']
    assert got['stamp_backwards'] and got['undecodable']
    assert got['stamp_late'] or skew > 0.002
    assert report['winches'][0]['samples'] > 200
    assert run.winches[0].lengths == lengths
    assert {k: got[k] for k in counters} == counters
    with BagReader(tmp_path / 'out') as bag:
        written = [(t, s) for t, _, s, _ in bag.raw_messages()]
    assert sum(t.endswith('cable_length') for t, _ in written) == len(lengths)
    events = [s for t, s in written if t.endswith('vernier_events')]
    assert len(events) == len(set(events))   # one message per releasing input message
