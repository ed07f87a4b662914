"""Bag I/O through rosbags: both storage formats, and a clear error naming the bag, the topic or
the type for truncated files, missing topics, unknown types and undecodable messages."""
import json
import shutil

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from cable_vernier.bag.errors import (BagCorruptError, BagError, BagNotFoundError,
                                      BagWriteError, MessageDecodeError, MissingTopicError,
                                      UnknownMessageTypeError, WrongMessageTypeError)
from cable_vernier.bag.io import BagReader, BagWriter, message_class
from cable_vernier.cli import main
from cable_vernier.core.errors import VernierError

STORE = get_typestore(Stores.ROS2_JAZZY)
JS = 'sensor_msgs/msg/JointState'
IMAGE = 'sensor_msgs/msg/Image'
PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


def joint_state(i):
    cls = STORE.types
    return cls[JS](header=cls['std_msgs/msg/Header'](
        stamp=cls['builtin_interfaces/msg/Time'](sec=i // 1000, nanosec=(i % 1000) * 1000000),
        frame_id=''), name=['drum'], position=np.array([0.01 * i]),
        velocity=np.array([], dtype=np.float64), effort=np.array([], dtype=np.float64))


def image(i, sensors=6):
    cls = STORE.types
    return cls[IMAGE](header=cls['std_msgs/msg/Header'](
        stamp=cls['builtin_interfaces/msg/Time'](sec=i // 1000, nanosec=(i % 1000) * 1000000),
        frame_id='mast'), height=sensors, width=1, encoding='rgb8', is_bigendian=0, step=3,
        data=np.full(3 * sensors, i % 256, dtype=np.uint8))


def write_plain_bag(path, storage, count=200):
    """A bag written with rosbags directly (another writer than ours)."""
    with Writer(path, version=9, storage_plugin=PLUGINS[storage]) as writer:
        js = writer.add_connection('/w1/joint_states', JS, typestore=STORE)
        im = writer.add_connection('/w1/color_readings', IMAGE, typestore=STORE)
        for i in range(count):
            writer.write(js, i * 1000000, STORE.serialize_cdr(joint_state(i), JS))
            writer.write(im, i * 1000000 + 1, STORE.serialize_cdr(image(i), IMAGE))
    return path


def storage_file(bag):
    return next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_reads_a_bag_from_another_writer(tmp_path, storage):
    bag_path = write_plain_bag(tmp_path / 'bag', storage)
    with BagReader(bag_path) as bag:
        assert bag.storage == storage
        assert {t: (i.msgtype, i.count) for t, i in bag.topics.items()} == {
            '/w1/joint_states': (JS, 200), '/w1/color_readings': (IMAGE, 200)}
        seen = list(bag.messages(['/w1/joint_states']))
    assert [t for _, t, _ in seen] == [i * 1000000 for i in range(200)]
    assert [float(m.position[0]) for _, _, m in seen] == [0.01 * i for i in range(200)]
    assert seen[7][2].header.stamp.nanosec == 7000000


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_our_writer_round_trip(tmp_path, storage):
    path = tmp_path / 'out'
    with BagWriter(path, storage) as writer:
        writer.add_topic('/a/color_readings', 'sensor_msgs/Image')  # short type name accepted
        for i in range(50):
            writer.write('/a/color_readings', 10 + i, image(i, sensors=4))
    with BagReader(path) as bag:
        assert bag.storage == storage
        messages = list(bag.messages())
    assert len(messages) == 50
    assert messages[3][2].data.tolist() == [3] * 12
    assert messages[3][2].encoding == 'rgb8'


def test_missing_topic_names_it(tmp_path):
    bag_path = write_plain_bag(tmp_path / 'bag', 'mcap', count=3)
    with BagReader(bag_path) as bag:
        with pytest.raises(MissingTopicError, match="'/w2/joint_states'") as info:
            list(bag.messages(['/w2/joint_states']))
        assert info.value.topic == '/w2/joint_states'
        assert '/w1/joint_states' in str(info.value)  # what is there, to help
        with pytest.raises(WrongMessageTypeError, match='color_readings.*Image.*JointState'):
            bag.require('/w1/color_readings', JS)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_truncated_file_names_the_bag(tmp_path, storage):
    bag_path = write_plain_bag(tmp_path / 'bag', storage, count=2000)
    data = storage_file(bag_path)
    with open(data, 'r+b') as f:
        f.truncate(data.stat().st_size // 2)
    with pytest.raises(BagCorruptError, match='truncated or corrupt') as info:
        with BagReader(bag_path) as bag:
            list(bag.messages())
    assert str(bag_path) in str(info.value)
    assert isinstance(info.value, VernierError)


def test_missing_bag_and_not_a_bag(tmp_path):
    with pytest.raises(BagNotFoundError, match='no such bag'):
        BagReader(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagCorruptError, match='not a rosbag2 bag.*metadata'):
        BagReader(tmp_path / 'empty').open()
    bag_path = write_plain_bag(tmp_path / 'bag', 'mcap', count=3)
    (bag_path / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    with pytest.raises(BagCorruptError, match='metadata key is missing'):
        BagReader(bag_path).open()


CUSTOM = 'my_msgs/msg/Weird'
CUSTOM_DEF = 'float64 value\nstring label\n'


def custom_bag(path, storage, with_definition):
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(CUSTOM_DEF, CUSTOM))
    with Writer(path, version=9, storage_plugin=PLUGINS[storage]) as writer:
        if with_definition:
            conn = writer.add_connection('/w1/weird', CUSTOM, typestore=store)
        else:  # like a bag from an old recorder that stored no definitions
            conn = writer.add_connection('/w1/weird', CUSTOM, msgdef='',
                                         rihs01='RIHS01_' + '0' * 64)
        msg = store.types[CUSTOM](value=2.5, label='x')
        writer.write(conn, 1, store.serialize_cdr(msg, CUSTOM))
    return path


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_unknown_type_named_unless_the_bag_defines_it(tmp_path, storage):
    with BagReader(custom_bag(tmp_path / 'defined', storage, True)) as bag:
        assert bag.known_type(CUSTOM)
        [(_, _, msg)] = list(bag.messages())
        assert (msg.value, msg.label) == (2.5, 'x')
    with BagReader(custom_bag(tmp_path / 'bare', storage, False)) as bag:
        assert not bag.known_type(CUSTOM)
        with pytest.raises(UnknownMessageTypeError, match="'/w1/weird'.*'my_msgs/msg/Weird'"):
            list(bag.messages())


def test_undecodable_message_names_topic_and_time(tmp_path):
    path = tmp_path / 'bad'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/w1/joint_states', JS, typestore=STORE)
        writer.write(conn, 123, b'\x00\x01\x00\x00\xff\xff')
    with BagReader(path) as bag:
        with pytest.raises(MessageDecodeError, match="'/w1/joint_states'.*123 ns"):
            list(bag.messages())


def test_writer_refuses_existing_path_and_unknown_type(tmp_path):
    (tmp_path / 'exists').mkdir()
    with pytest.raises(BagWriteError, match='exists'):
        BagWriter(tmp_path / 'exists')
    with pytest.raises(BagWriteError, match='storage'):
        BagWriter(tmp_path / 'x', storage='rosbag1')
    with BagWriter(tmp_path / 'new') as writer:
        with pytest.raises(UnknownMessageTypeError, match='my_msgs/msg/Nope'):
            writer.add_topic('/t', 'my_msgs/msg/Nope')
        with pytest.raises(BagWriteError, match="'/never'"):
            writer.write_raw('/never', 0, b'')
    assert message_class(JS).__msgtype__ == JS


def test_info_command_in_process(tmp_path, capsys):
    bag_path = write_plain_bag(tmp_path / 'bag', 'sqlite3', count=20)
    assert main(['bag', 'info', str(bag_path), '--json']) == 0
    info = json.loads(capsys.readouterr().out)
    assert info['storage'] == 'sqlite3' and info['messages'] == 40
    assert {t['name']: t['count'] for t in info['topics']} == {
        '/w1/joint_states': 20, '/w1/color_readings': 20}
    assert info['duration'] == pytest.approx(0.019, abs=1e-6)
    truncated = tmp_path / 'copy'
    shutil.copytree(bag_path, truncated)
    storage_file(truncated).write_bytes(b'SQLite format 3\x00garbage')
    assert main(['bag', 'info', str(truncated)]) == 2
    err = capsys.readouterr().err
    assert str(truncated) in err and err.count('\n') == 1
    assert isinstance(BagCorruptError('x', 'y'), BagError)
