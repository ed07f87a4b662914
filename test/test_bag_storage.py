"""Reading and writing storage files through rosbags' public API: BagReader's blocks are
rosbags' Reader.messages (same connections, times, bytes, order) on bags with many chunks
that overlap in time, several channels, topic subsets, compression, split bags and a
single .mcap file; damaged files give a BagError naming the bag and the file, never a crash
or fewer messages than counted; write_raw_many writes what write_raw writes."""
from __future__ import annotations

import itertools
import shutil

import numpy as np
import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from cable_vernier.bag.errors import BagError, BagWriteError, MessageCountError
from cable_vernier.bag.io import BagReader, BagWriter
from cable_vernier.cli import main

STORE = get_typestore(Stores.ROS2_JAZZY)
TOPICS = (('/a', 'std_msgs/msg/String'), ('/b', 'sensor_msgs/msg/Image'),
          ('/c', 'std_msgs/msg/String'))
PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


def write_bag(path, compression=None, seed=0, count=3000, storage='mcap'):
    """Messages of random sizes (MCAP chunks close every 1 MiB) whose times go back and
    forth, so that chunks overlap in time; some times repeat."""
    rng = np.random.default_rng(seed)
    writer = Writer(path, version=9, storage_plugin=PLUGINS[storage])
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
        return [(c.topic, c.msgtype, t, bytes(d)) for c, t, d in reader.messages(conns)]


def our_messages(path, topics, size):
    with BagReader(path) as bag:
        blocks = list(bag.raw_blocks(topics, size))
    assert all(0 < len(b) <= size for b in blocks)
    return [(c.topic, c.msgtype, t, bytes(d)) for c, t, d in itertools.chain(*blocks)]


@pytest.mark.parametrize('storage,compression', [
    ('mcap', None), ('mcap', CompressionMode.STORAGE), ('mcap', CompressionMode.FILE),
    ('mcap', CompressionMode.MESSAGE), ('sqlite3', None), ('sqlite3', CompressionMode.FILE)])
def test_same_messages_in_the_same_order_as_rosbags(tmp_path, storage, compression):
    path = write_bag(tmp_path / 'bag', compression, storage=storage)
    if storage == 'mcap' and compression is None:
        [file] = path.glob('*.mcap')
        with Reader(file) as reader:   # several chunks, as the order test needs
            assert reader.message_count == 3000
        assert file.stat().st_size > 3 * 2 ** 20
    for topics, size in (({'/a', '/b', '/c'}, 777), ({'/b'}, 1), ({'/a', '/c'}, 8192)):
        expected = rosbags_messages(path, topics)
        assert len(expected) > 500
        assert our_messages(path, topics, size) == expected


def test_a_single_mcap_file_and_a_split_bag(tmp_path):
    path = write_bag(tmp_path / 'bag', seed=3, count=1500)
    [storage_file] = path.glob('*.mcap')
    expected = rosbags_messages(storage_file, {'/a', '/b'})
    assert our_messages(storage_file, {'/a', '/b'}, 100) == expected
    # a split bag (two files in one directory, as ros2 bag record --max-bag-size makes):
    # read file after file, the files in metadata.yaml's order
    second = write_bag(tmp_path / 'second', seed=4, count=700)
    split = tmp_path / 'split'
    shutil.copytree(path, split)
    shutil.copy(next(second.glob('*.mcap')), split / 'part_1.mcap')
    meta = (split / 'metadata.yaml').read_text()
    counts = {t: sum(1 for m in rosbags_messages(p, {t})) for t, _ in TOPICS
              for p in (second,)}
    for topic, _ in TOPICS:
        old = sum(1 for _ in rosbags_messages(path, {topic}))
        meta = meta.replace(f'- message_count: {old}\n    topic_metadata:\n      name: {topic}\n',
                            f'- message_count: {old + counts[topic]}\n    topic_metadata:\n'
                            f'      name: {topic}\n')
    meta = meta.replace('relative_file_paths:\n  - bag.mcap\n',
                        'relative_file_paths:\n  - bag.mcap\n  - part_1.mcap\n')
    assert 'part_1.mcap' in meta
    (split / 'metadata.yaml').write_text(meta)
    everything = {'/a', '/b', '/c'}
    expected = rosbags_messages(path, everything) + rosbags_messages(second, everything)
    assert our_messages(split, everything, 333) == expected
    with BagReader(split) as bag:
        assert sum(i.count for i in bag.topics.values()) == 2200


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_damaged_files_give_a_bag_error_or_every_message(tmp_path, storage, capsys):
    clean = write_bag(tmp_path / 'clean', None, seed=5, count=2500, storage=storage)
    [storage_file] = [p for p in clean.iterdir() if p.name != 'metadata.yaml']
    original = storage_file.read_bytes()
    rng = np.random.default_rng(11)
    outcomes = []
    for case in range(24):
        damaged = tmp_path / f'damaged{case}'
        damaged.mkdir()
        (damaged / 'metadata.yaml').write_text((clean / 'metadata.yaml').read_text())
        raw = bytearray(original)
        if case % 3 == 2:   # truncated
            del raw[int(rng.integers(8, len(raw))):]
        else:
            start = int(rng.integers(0, len(raw) - 64))
            length = int(rng.integers(1, 32))
            if case % 3:   # bytes overwritten
                raw[start:start + length] = rng.integers(0, 256, length,
                                                         dtype=np.uint8).tobytes()
            else:          # bytes lost
                del raw[start:start + length]
        (damaged / storage_file.name).write_bytes(bytes(raw))
        try:
            with BagReader(damaged) as bag:
                got = sum(len(b) for b in bag.raw_blocks({'/a', '/b', '/c'}, 500))
            assert got == 2500   # never fewer than counted without an error
            outcomes.append('ok')
        except BagError as exc:   # anything else fails the test: a crash
            assert str(damaged) in str(exc)
            assert storage_file.name in str(exc) or isinstance(exc, MessageCountError)
            outcomes.append(type(exc).__name__)
        code = main(['bag', 'info', str(damaged)])   # does not read the messages
        err = capsys.readouterr().err
        assert code in (0, 2)
        if code == 2:   # one line naming the bag, no traceback
            assert str(damaged) in err and err.count('\n') == 1
    assert 'ok' in outcomes or storage == 'sqlite3'
    assert 'BagCorruptError' in outcomes


def test_damaged_metadata_gives_a_bag_error_naming_the_bag(tmp_path, capsys):
    clean = write_bag(tmp_path / 'clean', None, seed=6, count=300)
    text = (clean / 'metadata.yaml').read_bytes()
    [storage_file] = clean.glob('*.mcap')
    rng = np.random.default_rng(12)
    errors = 0
    for case in range(30):
        damaged = tmp_path / f'damaged{case}'
        damaged.mkdir()
        shutil.copy(storage_file, damaged / storage_file.name)
        raw = bytearray(text)
        if case % 3 == 0:   # truncated
            del raw[int(rng.integers(0, len(raw))):]
        elif case % 3 == 1:   # bytes overwritten, some not UTF-8
            start = int(rng.integers(0, len(raw) - 16))
            raw[start:start + 8] = rng.integers(0, 256, 8, dtype=np.uint8).tobytes()
        else:   # a number or a name changed
            raw = raw.replace(b'message_count: ', b'message_count: 9', 1) if case % 2 else \
                raw.replace(b'name: /b', b'name: /bb')
        (damaged / 'metadata.yaml').write_bytes(bytes(raw))
        try:
            with BagReader(damaged) as bag:
                sum(len(b) for b in bag.raw_blocks(None, 100))
        except BagError as exc:   # anything else fails the test: a crash
            assert str(damaged) in str(exc)
            errors += 1
        code = main(['bag', 'info', str(damaged)])
        err = capsys.readouterr().err
        assert code in (0, 2)
        if code == 2:
            assert str(damaged) in err and err.count('\n') == 1
    assert errors >= 10


def write_both(tmp_path, storage, compression, runs):
    """The same messages through write_raw one by one and through write_raw_many; the bag
    directories' files as bytes."""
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
                    writer.write_raw_many(topic, np.asarray(times), rows)
                elif bulk:
                    writer.write_raw_many(topic, times, data)
                else:
                    for t, d in zip(times, data):
                        writer.write_raw(topic, t, d)
        out.append({p.name: p.read_bytes() for p in sorted(path.iterdir())})
    return out


@pytest.mark.parametrize('storage,compression', [
    ('mcap', None), ('mcap', CompressionMode.MESSAGE), ('sqlite3', None)])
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
    with BagReader(tmp_path / 'single' / 'bag') as a, \
            BagReader(tmp_path / 'bulk' / 'bag') as b:
        first = [(t, c, bytes(d)) for t, _, c, d in a.raw_messages()]
        assert first == [(t, c, bytes(d)) for t, _, c, d in b.raw_messages()]
    assert len(first) == sum(len(times) for _, times, _ in runs)


def test_writing_refuses_times_out_of_range_and_bad_rows(tmp_path):
    with BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic('/a', 'std_msgs/msg/String')
        with pytest.raises(BagWriteError, match="'/a'.*-5 ns is out of range"):
            writer.write_raw('/a', -5, b'\x00\x01\x00\x00\x01\x00\x00\x00\x00')
        with pytest.raises(BagWriteError, match="'/a'.*out of range"):
            writer.write_raw_many('/a', [1, 2 ** 63], [b'', b''])
        with pytest.raises(BagWriteError, match="'/a'.*3 rows"):
            writer.write_raw_many('/a', [1, 2, 3], np.zeros((2, 4), dtype=np.uint8))


def test_storage_libraries_pinned_alike_in_setup_and_package_xml():
    """rosbags (and the mcap packages these tests write with) in one range in setup.py and
    package.xml, and the installed versions inside it."""
    import ast
    from importlib.metadata import version
    from pathlib import Path
    import xml.etree.ElementTree as ET
    packaging = pytest.importorskip('packaging.requirements')
    root = Path(__file__).resolve().parent.parent
    setup = ast.parse((root / 'setup.py').read_text())
    call = next(n for n in ast.walk(setup) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', '') == 'setup')
    options = {k.arg: ast.literal_eval(k.value) for k in call.keywords
               if k.arg in ('install_requires', 'extras_require')}
    wanted = options['install_requires'] + options['extras_require']['test']
    ranges = {r.name: r.specifier for r in map(packaging.Requirement, wanted)}
    manifest = ET.parse(root / 'package.xml').getroot()
    for name in ('rosbags', 'mcap', 'mcap-ros2-support'):
        spec = ranges[name]
        assert spec, f'{name} is not pinned in setup.py'
        [dep] = [e for e in manifest if e.text == f'python3-{name}']
        assert {f'>={dep.get("version_gte")}', f'<{dep.get("version_lt")}'} == \
            {str(s) for s in spec}, name
        assert version(name) in spec, f'{name} {version(name)} is outside {spec}'
