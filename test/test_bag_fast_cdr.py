"""The fast JointState / Image CDR decoders against rosbags' deserializer: the same fields on
every message rosbags or rclpy serializes, and on damaged bytes the same outcome (rosbags'
value or rosbags' error, reached through the fallback)."""
from dataclasses import fields, is_dataclass

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

import cable_vernier.ros  # noqa: F401  (before rclpy: discovery confined to this host)
from cable_vernier.bag.fast_cdr import encode_joint_state, fast_decoder, IMAGE, JOINT_STATE
from cable_vernier.bag.io import BagReader, with_fallback
from rclpy.serialization import serialize_message  # noqa: I100
from sensor_msgs.msg import Image as RclpyImage, JointState as RclpyJointState

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
FAST = {t: fast_decoder(t, STORE) for t in (JOINT_STATE, IMAGE)}
GENERIC = {t: (lambda data, t=t: STORE.deserialize_cdr(data, t)) for t in (JOINT_STATE, IMAGE)}
DECODE = {t: with_fallback(FAST[t], GENERIC[t]) for t in (JOINT_STATE, IMAGE)}

text = st.text(alphabet=st.characters(blacklist_categories=('Cs',)), max_size=12)
rclpy_text = st.text(alphabet=st.characters(blacklist_categories=('Cs',),
                                            blacklist_characters='\x00'), max_size=12)
doubles = st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5)
sec = st.integers(-2 ** 31, 2 ** 31 - 1)
nanosec = st.integers(0, 2 ** 32 - 1)
uint32 = st.integers(0, 2 ** 32 - 1)


def fields_of(value):
    """Everything that could differ: class, every field, array dtype/shape/bytes."""
    if is_dataclass(value):
        return (type(value).__name__,
                tuple((f.name, fields_of(getattr(value, f.name))) for f in fields(value)))
    if isinstance(value, np.ndarray):
        return ('ndarray', value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, list):
        return ('list', tuple(fields_of(v) for v in value))
    return (type(value).__name__, value)


def outcome(decode, data):
    try:
        return ('ok', fields_of(decode(data)))
    except Exception as exc:
        return ('error', type(exc).__name__, str(exc))


def check(msgtype, data, expect_fast=None):
    """The decoder replay uses gives rosbags' outcome; the fast path, when it answers, gives
    rosbags' fields."""
    data = bytes(data)
    want = outcome(GENERIC[msgtype], data)
    assert outcome(DECODE[msgtype], data) == want
    fast = FAST[msgtype](data)
    if fast is not None:
        assert want[0] == 'ok' and fields_of(fast) == want[1]
    if expect_fast is not None:
        assert (fast is not None) == expect_fast
    return want


def rosbags_joint_state(stamp, frame_id, names, position, velocity, effort):
    return T[JOINT_STATE](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](*stamp),
                                        frame_id=frame_id),
        name=list(names), position=np.array(position, dtype=np.float64),
        velocity=np.array(velocity, dtype=np.float64),
        effort=np.array(effort, dtype=np.float64))


def rosbags_image(stamp, frame_id, height, width, encoding, is_bigendian, step, data):
    return T[IMAGE](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](*stamp),
                                        frame_id=frame_id),
        height=height, width=width, encoding=encoding, is_bigendian=is_bigendian, step=step,
        data=np.frombuffer(bytes(data), dtype=np.uint8))


joint_states = st.builds(rosbags_joint_state, st.tuples(sec, nanosec), text,
                         st.lists(text, max_size=4), doubles, doubles, doubles)
images = st.builds(rosbags_image, st.tuples(sec, nanosec), text, uint32, uint32, text,
                   st.integers(0, 255), uint32, st.binary(max_size=40))


@settings(max_examples=300, deadline=None)
@given(joint_states, st.booleans())
def test_joint_state_serialized_by_rosbags(msg, little_endian):
    data = STORE.serialize_cdr(msg, JOINT_STATE, little_endian=little_endian)
    assert check(JOINT_STATE, data, expect_fast=little_endian)[0] == 'ok'


@settings(max_examples=300, deadline=None)
@given(images, st.booleans())
def test_image_serialized_by_rosbags(msg, little_endian):
    data = STORE.serialize_cdr(msg, IMAGE, little_endian=little_endian)
    assert check(IMAGE, data, expect_fast=little_endian)[0] == 'ok'


@settings(max_examples=200, deadline=None)
@given(st.tuples(sec, nanosec), rclpy_text, st.lists(rclpy_text, max_size=4), doubles,
       doubles, doubles)
def test_joint_state_serialized_by_rclpy(stamp, frame_id, names, position, velocity, effort):
    msg = RclpyJointState(name=names, position=position, velocity=velocity, effort=effort)
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.header.frame_id = frame_id
    want = check(JOINT_STATE, serialize_message(msg))
    if want[0] == 'ok':   # rosbags refuses rclpy's 8 trailing bytes after an empty sequence
        assert want == outcome(GENERIC[JOINT_STATE], bytes(STORE.serialize_cdr(
            rosbags_joint_state(stamp, frame_id, names, position, velocity, effort),
            JOINT_STATE)))


@settings(max_examples=200, deadline=None)
@given(st.tuples(sec, nanosec), rclpy_text, uint32, uint32, rclpy_text, st.integers(0, 255),
       uint32, st.binary(max_size=40))
def test_image_serialized_by_rclpy(stamp, frame_id, height, width, encoding, is_bigendian,
                                   step, data):
    msg = RclpyImage(height=height, width=width, encoding=encoding, is_bigendian=is_bigendian,
                     step=step, data=data)
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.header.frame_id = frame_id
    want = check(IMAGE, serialize_message(msg), expect_fast=True)
    assert want == outcome(GENERIC[IMAGE], bytes(STORE.serialize_cdr(
        rosbags_image(stamp, frame_id, height, width, encoding, is_bigendian, step, data),
        IMAGE)))


def test_typical_messages_take_the_fast_path():
    """The shapes replay sees all the time: one named joint, a 3-sensor rgb8 column."""
    js = rosbags_joint_state((1000, 5), '', ['drum'], [1.5], [0.0], [0.0])
    check(JOINT_STATE, STORE.serialize_cdr(js, JOINT_STATE), expect_fast=True)
    image = rosbags_image((1000, 5), 'mast', 3, 1, 'rgb8', 0, 3, bytes(range(9)))
    check(IMAGE, STORE.serialize_cdr(image, IMAGE), expect_fast=True)
    rclpy_js = RclpyJointState(name=['drum'], position=[1.5], velocity=[0.0], effort=[0.0])
    check(JOINT_STATE, serialize_message(rclpy_js), expect_fast=True)


@st.composite
def damaged(draw, messages, msgtype):
    """A valid message's bytes, then cut, extended, overwritten or with a count replaced."""
    data = bytearray(STORE.serialize_cdr(draw(messages), msgtype))
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(['cut', 'extend', 'byte', 'word']))
        if kind == 'cut':
            del data[draw(st.integers(0, len(data))):]
        elif kind == 'extend':
            data += draw(st.binary(min_size=1, max_size=12))
        elif data and kind == 'byte':
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        elif len(data) >= 4:
            at = draw(st.integers(0, len(data) - 4))
            data[at:at + 4] = draw(st.sampled_from([0, 1, 2, 3, 7, 255, 2 ** 31, 2 ** 32 - 1,
                                                    draw(uint32)])).to_bytes(4, 'little')
    return bytes(data)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(damaged(joint_states, JOINT_STATE))
def test_damaged_joint_state_gives_rosbags_outcome(data):
    check(JOINT_STATE, data)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(damaged(images, IMAGE))
def test_damaged_image_gives_rosbags_outcome(data):
    check(IMAGE, data)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=80), st.sampled_from([JOINT_STATE, IMAGE]))
def test_random_bytes_give_rosbags_outcome(data, msgtype):
    check(msgtype, data)
    check(msgtype, b'\x00\x01\x00\x00' + data)


@pytest.mark.parametrize('data', [b'', b'\x00', b'\x00\x01\x00', b'\x00\x01\x00\x00',
                                  b'\x00\x01\x00\x00' + bytes(12),
                                  b'\x01\x01\x00\x00' + bytes(40)])
def test_short_and_odd_headers(data):
    for msgtype in (JOINT_STATE, IMAGE):
        check(msgtype, data)


def test_not_utf8_strings_fall_back_to_rosbags_error():
    js = rosbags_joint_state((1, 2), 'ab', ['cd'], [1.0], [], [])
    data = bytearray(STORE.serialize_cdr(js, JOINT_STATE))
    data[data.index(b'cd')] = 0xff
    assert check(JOINT_STATE, data, expect_fast=False)[0] == 'error'


def test_no_fast_path_for_other_types_or_redefined_ones():
    assert fast_decoder('std_msgs/msg/String', STORE) is None
    store = get_typestore(Stores.ROS2_JAZZY)
    store.fielddefs = dict(store.fielddefs)
    store.fielddefs[IMAGE] = ([], [('data', store.fielddefs[IMAGE][1][-1][1])])
    assert fast_decoder(IMAGE, store) is None
    assert fast_decoder(IMAGE, STORE) is not None


def test_bag_reader_decodes_like_rosbags(tmp_path):
    """Through a real bag (the path replay takes): same messages, corrupt ones fail alike."""
    path = tmp_path / 'bag'
    sent = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        js = writer.add_connection('/w/joint_states', JOINT_STATE, typestore=STORE)
        im = writer.add_connection('/w/color_readings', IMAGE, typestore=STORE)
        for i in range(50):
            a = bytes(STORE.serialize_cdr(rosbags_joint_state(
                (i, 7 * i), 'f' * (i % 5), ['drum'] * (i % 3), [0.1 * i] * (i % 3), [],
                [1.0] * (i % 2)), JOINT_STATE))
            b = bytes(STORE.serialize_cdr(rosbags_image(
                (i, 0), '', 3, 1, 'rgb8', 0, 3, bytes(range(i % 11))), IMAGE))
            if i == 30:
                a = a[:len(a) // 2]
            writer.write(js, 2 * i, a)
            writer.write(im, 2 * i + 1, b)
            sent += [(JOINT_STATE, a), (IMAGE, b)]
    with BagReader(path) as bag:
        got = [(topic, outcome(lambda d: bag.deserialize(topic, msgtype, t, d), data))
               for topic, msgtype, t, data in bag.raw_messages()]
    want = [outcome(GENERIC[msgtype], data) for msgtype, data in sent]
    assert [o[0] for o in want].count('error') == 1
    assert [o[0] for _, o in got] == [o[0] for o in want]
    assert [o for _, o in got if o[0] == 'ok'] == [o for o in want if o[0] == 'ok']


@settings(max_examples=300, deadline=None)
@given(st.tuples(sec, nanosec), text, st.lists(text, max_size=4), doubles, doubles, doubles,
       st.booleans())
def test_joint_state_encoder_writes_rosbags_bytes(stamp, frame_id, names, position, velocity,
                                                  effort, as_arrays):
    """replay's cable_length bytes are rosbags' serialize_cdr bytes (tuples or arrays in)."""
    want = bytes(STORE.serialize_cdr(rosbags_joint_state(stamp, frame_id, names, position,
                                                         velocity, effort), JOINT_STATE))
    values = [np.array(v, dtype=np.float64) if as_arrays else tuple(v)
              for v in (position, velocity, effort)]
    assert encode_joint_state(*stamp, frame_id, names, *values) == want
