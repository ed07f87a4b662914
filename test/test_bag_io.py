"""Bag I/O through rosbags: both storage formats, and a clear error naming the bag, the topic or
the type for truncated files, missing topics, unknown types and undecodable messages."""
import json
import shutil

import numpy as np
import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from cable_vernier.bag.errors import (BagCorruptError, BagError, BagNotFoundError,
                                      BagWriteError, MessageCountError, MessageDecodeError,
                                      MissingTopicError, UnknownMessageTypeError,
                                      WrongMessageTypeError)
from cable_vernier.bag.io import BagReader, BagWriter, message_class, qos_profile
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


def write_plain_bag(path, storage, count=200, qos=()):
    """A bag written with rosbags directly (another writer than ours)."""
    with Writer(path, version=9, storage_plugin=PLUGINS[storage]) as writer:
        js = writer.add_connection('/w1/joint_states', JS, typestore=STORE,
                                   offered_qos_profiles=list(qos))
        im = writer.add_connection('/w1/color_readings', IMAGE, typestore=STORE,
                                   offered_qos_profiles=list(qos))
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


def edit_metadata(bag_path, old, new):
    """metadata.yaml with ``old`` replaced by ``new`` (which must be there)."""
    meta = bag_path / 'metadata.yaml'
    text = meta.read_text()
    assert old in text
    meta.write_text(text.replace(old, new))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_metadata_qos_other_than_the_channels_is_read_by_name_and_type(tmp_path, storage):
    """rosbag2 matches metadata topics to storage channels by name (and type); rosbags'
    directory reader wants equal QoS lists and read 0 messages of this bag, exit 0."""
    bag_path = write_plain_bag(tmp_path / 'bag', storage, count=30, qos=[qos_profile()])
    edit_metadata(bag_path, 'reliability: reliable', 'reliability: best_effort')
    edit_metadata(bag_path, 'depth: 10', 'depth: 7')
    with BagReader(bag_path) as bag:
        info = bag.topics
        assert {t: i.count for t, i in info.items()} == {
            '/w1/joint_states': 30, '/w1/color_readings': 30}
        # the QoS offered is the metadata's, as rosbag2 reports it
        assert {q.depth for q in info['/w1/joint_states'].qos} == {7}
        seen = [(t, s) for t, s, _ in bag.messages()]
        blocks = [len(times) for _, times, _ in bag.raw_columns(None, 7)]
    assert len(seen) == 60 and sum(blocks) == 60
    assert [s for t, s in seen if t == '/w1/joint_states'] == [i * 1000000 for i in range(30)]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_metadata_counting_messages_the_storage_lacks_is_refused(tmp_path, storage, capsys):
    bag_path = write_plain_bag(tmp_path / 'bag', storage, count=30)
    renamed = tmp_path / 'renamed'
    shutil.copytree(bag_path, renamed)
    edit_metadata(renamed, 'name: /w1/joint_states', 'name: /w1/joints')
    with pytest.raises(MessageCountError) as info:
        BagReader(renamed).open()
    assert (info.value.topic, info.value.counted, info.value.readable) == ('/w1/joints', 30, 0)
    assert str(renamed) in str(info.value) and '30' in str(info.value)
    retyped = tmp_path / 'retyped'
    shutil.copytree(bag_path, retyped)
    edit_metadata(retyped, f'type: {IMAGE}', 'type: sensor_msgs/msg/CompressedImage')
    with pytest.raises(MessageCountError, match='color_readings.*CompressedImage.*30.*0'):
        BagReader(retyped).open()
    more = tmp_path / 'more'
    shutil.copytree(bag_path, more)
    edit_metadata(more, '- message_count: 30\n', '- message_count: 31\n')
    with pytest.raises(MessageCountError, match='31.*30'):
        BagReader(more).open()
    for path in (renamed, retyped, more):
        assert main(['bag', 'info', str(path)]) == 2
        assert main(['replay', str(path)]) == 2
        err = capsys.readouterr().err
        assert str(path) in err and 'metadata.yaml counts' in err


def mcap_package_bag(path, count):
    """A single .mcap file written by the official ``mcap`` package's ROS 2 writer (its own
    channel metadata: no offered_qos_profiles), JointState and Image."""
    from mcap_ros2.writer import Writer as McapRos2Writer
    with open(path, 'wb') as f:
        writer = McapRos2Writer(f)
        schemas = {t: writer.register_msgdef(t, STORE.generate_msgdef(t, ros_version=2)[0])
                   for t in (JS, IMAGE)}
        for i in range(count):
            stamp = {'sec': i // 1000, 'nanosec': (i % 1000) * 1000000}
            writer.write_message('/w1/joint_states', schemas[JS], {
                'header': {'stamp': stamp, 'frame_id': ''}, 'name': ['drum'],
                'position': [0.01 * i], 'velocity': [], 'effort': []}, log_time=i * 1000000)
            writer.write_message('/w1/color_readings', schemas[IMAGE], {
                'header': {'stamp': stamp, 'frame_id': 'mast'}, 'height': 6, 'width': 1,
                'encoding': 'rgb8', 'is_bigendian': 0, 'step': 3,
                'data': bytes([i % 256]) * 18}, log_time=i * 1000000 + 1)
        writer.finish()
    return path


def test_a_bag_from_the_mcap_package_is_read_alone_and_packed_into_a_directory(tmp_path):
    pytest.importorskip('mcap_ros2.writer')
    single = mcap_package_bag(tmp_path / 'other.mcap', 40)
    # the same topics and counts from rosbags: its metadata.yaml, with the other file
    packed = write_plain_bag(tmp_path / 'packed', 'mcap', count=40, qos=[qos_profile()])
    (packed / storage_file(packed).name).write_bytes(single.read_bytes())
    for path in (single, packed):
        with BagReader(path) as bag:
            assert {t: (i.msgtype, i.count) for t, i in bag.topics.items()} == {
                '/w1/joint_states': (JS, 40), '/w1/color_readings': (IMAGE, 40)}
            joints = [(t, m) for _, t, m in bag.messages(['/w1/joint_states'])]
            images = [m for _, _, m in bag.messages(['/w1/color_readings'])]
        assert [t for t, _ in joints] == [i * 1000000 for i in range(40)]
        assert [float(m.position[0]) for _, m in joints] == [0.01 * i for i in range(40)]
        assert joints[7][1].header.stamp.nanosec == 7000000
        assert [m.data.tolist() for m in images[:2]] == [[0] * 18, [1] * 18]


def test_compressed_bag_whose_metadata_the_files_do_not_match_is_refused(tmp_path):
    """File-compressed bags are read through rosbags' directory reader (it decompresses
    them), which pairs topics only on equal QoS: what it leaves out is refused when the read
    ends, not replayed short."""
    path = tmp_path / 'bag'
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.FILE, CompressionFormat.ZSTD)
    with writer:
        conn = writer.add_connection('/w1/joint_states', JS, typestore=STORE,
                                     offered_qos_profiles=[qos_profile()])
        for i in range(25):
            writer.write(conn, i * 1000000, STORE.serialize_cdr(joint_state(i), JS))
    with BagReader(path) as bag:
        assert len(list(bag.messages())) == 25
    edit_metadata(path, 'depth: 10', 'depth: 3')
    with BagReader(path) as bag:
        with pytest.raises(MessageCountError, match="'/w1/joint_states'.*25.*only 0") as info:
            list(bag.raw_messages(['/w1/joint_states']))
    assert (info.value.counted, info.value.readable) == (25, 0)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('keep', [0.5, 0.97])
def test_cli_on_a_truncated_bag_names_the_bag_the_file_and_the_reason(
        tmp_path, storage, keep, capsys):
    bag_path = write_plain_bag(tmp_path / 'bag', storage, count=2000)
    data = storage_file(bag_path)
    with open(data, 'r+b') as f:
        f.truncate(int(data.stat().st_size * keep))
    for command in (['replay', str(bag_path)], ['replay', str(bag_path), '--json'],
                    ['replay', str(bag_path), '--out', str(tmp_path / 'out')]):
        shutil.rmtree(tmp_path / 'out', ignore_errors=True)
        assert main(command) == 2
        err = capsys.readouterr().err
        assert err.count('\n') == 1, err
        assert str(bag_path) in err and data.name in err and 'truncated or corrupt' in err
