"""Message -> core input conversions, on rclpy messages and on the same messages after a CDR
round trip through rosbags (what bag replay sees)."""
import math

from cable_vernier.pipeline.conversions import (float_to_stamp, image_to_readings,
                                                joint_state_to_angle, stamp_to_float)
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Image, JointState

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def via_rosbags(msg, msgtype):
    """The message as rosbags deserializes it from a bag (CDR round trip through rosbags).

    JointState is rebuilt field by field: rclpy's serialize_message leaves 8 trailing bytes
    after an empty float64 sequence, which rosbags' strict deserializer refuses.
    """
    if msgtype == 'image':
        return TYPESTORE.deserialize_cdr(serialize_message(msg), 'sensor_msgs/msg/Image')
    types = TYPESTORE.types
    time = types['builtin_interfaces/msg/Time']
    stamp = time(sec=msg.header.stamp.sec, nanosec=msg.header.stamp.nanosec)
    native = types['sensor_msgs/msg/JointState'](
        header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=msg.header.frame_id),
        name=list(msg.name), position=np.array(msg.position, dtype=np.float64),
        velocity=np.array(msg.velocity, dtype=np.float64),
        effort=np.array(msg.effort, dtype=np.float64))
    raw = TYPESTORE.serialize_cdr(native, 'sensor_msgs/msg/JointState')
    return TYPESTORE.deserialize_cdr(raw, 'sensor_msgs/msg/JointState')


def joint_state(names, positions, sec=12, nanosec=500_000_000):
    msg = JointState(name=list(names), position=[float(p) for p in positions])
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nanosec
    return msg


def image(rows, encoding, height=None, width=1, step=None, sec=3, nanosec=250_000_000):
    rows = np.asarray(rows, dtype=np.uint8)
    channels = 1 if rows.ndim == 1 else rows.shape[1]
    msg = Image(height=len(rows) if height is None else height, width=width,
                encoding=encoding, step=channels * width if step is None else step)
    msg.data = rows.reshape(-1).tobytes()
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nanosec
    return msg


BOTH = pytest.mark.parametrize('kind', ['rclpy', 'rosbags'])


def convert(msg, kind):
    if kind == 'rclpy':
        return msg
    return via_rosbags(msg, 'joint_state' if isinstance(msg, JointState) else 'image')


@BOTH
def test_joint_state_picks_the_drum_joint(kind):
    msg = convert(joint_state(['arm', 'drum', 'other'], [1.0, -7.25, 3.0]), kind)
    assert joint_state_to_angle(msg, 'drum') == (12.5, -7.25)


@BOTH
def test_joint_state_without_the_drum_joint_is_refused(kind):
    result = joint_state_to_angle(convert(joint_state(['arm'], [1.0]), kind), 'drum')
    assert isinstance(result, str) and "'drum'" in result and 'arm' in result


@BOTH
@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_joint_state_non_finite_angle_is_refused(kind, value):
    result = joint_state_to_angle(convert(joint_state(['drum'], [value]), kind), 'drum')
    assert isinstance(result, str) and 'finite' in result


def test_joint_state_with_missing_positions_is_refused():
    msg = JointState(name=['a', 'drum'], position=[1.0])
    assert 'positions' in joint_state_to_angle(msg, 'drum')


def test_garbage_is_refused_not_raised():
    assert isinstance(joint_state_to_angle(object(), 'drum'), str)
    assert isinstance(image_to_readings(object(), 6), str)


@BOTH
def test_rgb8_column_gives_one_reading_per_sensor_lowest_first(kind):
    rows = [[200, 40, 40], [40, 180, 60], [0, 0, 0], [40, 60, 200]]
    stamp, readings = image_to_readings(convert(image(rows, 'rgb8'), kind), 4)
    assert stamp == 3.25
    assert readings.shape == (4, 3) and readings.dtype == np.uint8
    assert readings.tolist() == rows


@BOTH
def test_bgr8_is_reordered_to_rgb(kind):
    rows = [[1, 2, 3], [4, 5, 6]]
    _, readings = image_to_readings(convert(image(rows, 'bgr8'), kind), 2)
    assert readings.tolist() == [[3, 2, 1], [6, 5, 4]]


@BOTH
def test_mono8_gives_class_ids(kind):
    _, ids = image_to_readings(convert(image([0, 2, 0, 3, 1, 0], 'mono8'), kind), 6)
    assert ids.shape == (6,) and ids.tolist() == [0, 2, 0, 3, 1, 0]


def test_padded_rows_use_the_step():
    msg = image([[9, 8, 7, 0], [6, 5, 4, 0]], 'rgb8', step=4)
    _, readings = image_to_readings(msg, 2)
    assert readings.tolist() == [[9, 8, 7], [6, 5, 4]]


@pytest.mark.parametrize('build, words', [
    (lambda: image([[1, 2, 3]] * 5, 'rgb8'), 'expected 6x1'),
    (lambda: image([[1, 2, 3]] * 6, 'rgb8', width=2), 'expected 6x1'),
    (lambda: image([1] * 6, 'mono16'), 'encoding'),
    (lambda: image([[1, 2, 3]] * 6, 'rgb8', step=2), 'step'),
    (lambda: image([[1, 2, 3]] * 3, 'rgb8', height=6), 'data bytes'),
])
def test_bad_images_are_refused_with_a_reason(build, words):
    result = image_to_readings(build(), 6)
    assert isinstance(result, str) and words in result


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, 999_999_999))
def test_stamps_round_trip(sec, nanosec):
    seconds = stamp_to_float(type('T', (), {'sec': sec, 'nanosec': nanosec}))
    back = float_to_stamp(seconds)
    # float seconds keep ~0.2 us at 2^31 s
    assert abs((back[0] - sec) * 1e9 + back[1] - nanosec) < 1000


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 255), st.integers(0, 255), st.integers(0, 255)),
                min_size=1, max_size=12))
def test_any_rgb_column_survives_the_bag_round_trip(rows):
    msg = image(rows, 'rgb8')
    live = image_to_readings(msg, len(rows))
    replay = image_to_readings(via_rosbags(msg, 'image'), len(rows))
    assert live[0] == replay[0]
    assert np.array_equal(live[1], replay[1]) and live[1].tolist() == [list(r) for r in rows]
