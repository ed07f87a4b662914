"""Chunk-at-a-time MCAP reading (what replay's BagReader.raw_blocks uses) against rosbags'
Reader.messages: the same (connection, time, bytes) in the same order on bags with many
chunks that overlap in time, several channels, topic subsets, zstd chunks, file
compression, a single .mcap file, and the same outcome on damaged files."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from cable_vernier.bag import mcap_bulk
from cable_vernier.bag.errors import BagError
from cable_vernier.bag.io import BagReader

STORE = get_typestore(Stores.ROS2_JAZZY)
TOPICS = (('/a', 'std_msgs/msg/String'), ('/b', 'sensor_msgs/msg/Image'),
          ('/c', 'std_msgs/msg/String'))


def write_bag(path, compression=None, seed=0, count=3000):
    """Messages of random sizes (chunks close every 1 MiB) whose times go back and forth,
    so that chunks overlap in time; some times repeat."""
    rng = np.random.default_rng(seed)
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compression is not None:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    with writer:
        conns = [writer.add_connection(topic, msgtype, typestore=STORE)
                 for topic, msgtype in TOPICS]
        t = 10**9
        for i in range(count):
            t += int(rng.integers(0, 2_000_000))
            jitter = int(rng.integers(-400_000_000, 5)) if rng.random() < 0.05 else 0
            k = int(rng.integers(0, 3))
            size = int(rng.integers(8, 4000))
            writer.write(conns[k], max(0, t + jitter), bytes([i % 251]) * size)
    return path


def rosbags_messages(path, topics):
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        return [(c.topic, c.id, t, bytes(d)) for c, t, d in reader.messages(conns)]


def bulk_messages(path, topics):
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        found = mcap_bulk.messages(reader, conns)
        assert found is not None
        return [(c.topic, c.id, t, bytes(d)) for c, t, d in found]


@pytest.mark.parametrize('compression', [None, CompressionMode.STORAGE, CompressionMode.FILE])
def test_same_messages_in_the_same_order(tmp_path, compression):
    path = write_bag(tmp_path / 'bag', compression)
    with Reader(path) as reader:
        chunks = reader.storage.storages[0].chunks if hasattr(reader.storage, 'storages') \
            else reader.storage.chunks
        spans = sorted((c.message_start_time, c.message_end_time) for c in chunks)
    assert len(spans) > 3
    assert any(b[0] <= a[1] for a, b in zip(spans, spans[1:]))   # chunks overlap in time
    for topics in ({'/a', '/b', '/c'}, {'/b'}, {'/a', '/c'}):
        expected = rosbags_messages(path, topics)
        assert bulk_messages(path, topics) == expected
        with BagReader(path) as bag:
            blocks = list(bag.raw_blocks(topics, 777))
        got = [(c.topic, c.id, t, bytes(d)) for c, t, d in itertools.chain(*blocks)]
        assert got == expected


def test_a_single_mcap_file(tmp_path):
    path = write_bag(tmp_path / 'bag', seed=3, count=1500)
    [storage_file] = path.glob('*.mcap')
    expected = rosbags_messages(storage_file, {'/a', '/b'})
    assert bulk_messages(storage_file, {'/a', '/b'}) == expected


def test_other_storages_are_left_to_rosbags(tmp_path):
    path = tmp_path / 'sqlite'
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conn = writer.add_connection('/a', 'std_msgs/msg/String', typestore=STORE)
        writer.write(conn, 5, b'\x00\x01\x00\x00\x01\x00\x00\x00\x00')
    with Reader(path) as reader:
        assert mcap_bulk.messages(reader, list(reader.connections)) is None


def test_damaged_files_give_the_same_outcome(tmp_path):
    clean = write_bag(tmp_path / 'clean', None, seed=5, count=2500)
    [storage_file] = clean.glob('*.mcap')
    original = storage_file.read_bytes()
    rng = np.random.default_rng(11)
    outcomes = set()
    for case in range(25):
        damaged = tmp_path / f'damaged{case}'
        damaged.mkdir()
        (damaged / 'metadata.yaml').write_text((clean / 'metadata.yaml').read_text())
        raw = bytearray(original)
        start = int(rng.integers(0, len(raw) - 64))
        length = int(rng.integers(1, 32))
        if case % 2:   # bytes overwritten
            raw[start:start + length] = rng.integers(0, 256, length, dtype=np.uint8).tobytes()
        else:          # bytes lost
            del raw[start:start + length]
        (damaged / storage_file.name).write_bytes(bytes(raw))
        try:
            expected = ('ok', rosbags_messages(damaged, {'/a', '/b', '/c'}))
        except Exception:
            expected = ('error',)
        try:
            with BagReader(damaged) as bag:
                got = ('ok', [(c.topic, c.id, t, bytes(d)) for c, t, d in itertools.chain(
                    *bag.raw_blocks({'/a', '/b', '/c'}, 500))])
        except BagError:
            got = ('error',)
        assert got == expected
        outcomes.add(expected[0])
    assert outcomes == {'ok', 'error'}


def write_both(tmp_path, storage, compression, runs):
    """The same messages through write_raw one by one and through write_raw_many; the bag
    directories' files as bytes."""
    from cable_vernier.bag.io import BagWriter
    out = []
    for name, bulk in (('single', False), ('bulk', True)):
        path = tmp_path / name / 'bag'
        path.parent.mkdir()
        writer = BagWriter(path, storage)
        if compression is not None:
            writer.writer.set_compression(compression, CompressionFormat.ZSTD)
        with writer:
            for topic, msgtype in TOPICS:
                writer.add_topic(topic, msgtype)
            for topic, times, data in runs:
                if bulk and len({len(d) for d in data}) == 1:   # as (messages, size) rows
                    rows = np.frombuffer(b''.join(data), dtype=np.uint8).reshape(len(data), -1)
                    writer.write_raw_many(topic, times, rows)
                elif bulk:
                    writer.write_raw_many(topic, times, data)
                else:
                    for t, d in zip(times, data):
                        writer.write_raw(topic, t, d)
        out.append({p.name: p.read_bytes() for p in sorted(path.iterdir())})
    return out


@pytest.mark.parametrize('storage,compression', [
    ('mcap', None), ('mcap', CompressionMode.STORAGE), ('mcap', CompressionMode.MESSAGE),
    ('sqlite3', None)])
def test_bulk_writing_writes_the_same_bag(tmp_path, storage, compression):
    rng = np.random.default_rng(2)
    runs = []
    t = 10**9
    for _ in range(40):
        topic = TOPICS[int(rng.integers(0, 3))][0]
        count = int(rng.integers(1, 400))
        times, data = [], []
        same = int(rng.integers(1, 6000)) if rng.random() < 0.5 else None   # one size
        for _ in range(count):
            t += int(rng.integers(-1000, 3_000_000))   # times need not grow
            times.append(t)
            data.append(bytes([int(rng.integers(0, 256))])
                        * (same or int(rng.integers(1, 6000))))
        runs.append((topic, times, data))
    single, bulk = write_both(tmp_path, storage, compression, runs)
    assert single.keys() == bulk.keys()
    for name in single:
        if name.endswith('.db3'):   # sqlite pages may differ; compare what is stored
            continue
        assert single[name] == bulk[name], name
    if storage == 'mcap' and compression is None:
        assert sum(len(v) for v in single.values()) > 3 * 2 ** 20   # several chunks
    with BagReader(tmp_path / 'single' / 'bag') as a, \
            BagReader(tmp_path / 'bulk' / 'bag') as b:
        assert [(t, c, bytes(d)) for t, _, c, d in a.raw_messages()] == \
            [(t, c, bytes(d)) for t, _, c, d in b.raw_messages()]
