"""Message -> core input, for rclpy messages and rosbags-deserialized ones alike.

Both kinds have the same field names (``header.stamp.sec``, ``name``, ``position``, ``height``,
``encoding``, ``data``...), so the live node and offline bag replay share these functions
and feed the core exactly the same numbers. No rclpy import here: bag replay need not start
ROS. A bad message gives back a short reason (str) instead of raising; callers count it.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

# Encodings of sensor_msgs/Image accepted on color_readings: bytes per pixel.
RGB_ENCODINGS = {'rgb8': 3, 'bgr8': 3}
CLASS_ENCODINGS = {'mono8': 1}


def stamp_to_float(stamp: Any) -> float:
    """builtin_interfaces/Time (rclpy or rosbags) -> float seconds."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def float_to_stamp(seconds: float) -> tuple[int, int]:
    """Float seconds -> (sec, nanosec) with nanosec in [0, 1e9)."""
    nanoseconds = int(round(seconds * 1e9))
    return nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000


def joint_state_to_angle(msg: Any, drum_joint: str) -> tuple[float, float] | str:
    """(stamp, drum angle in rad) from a sensor_msgs/JointState, or why it is unusable."""
    try:
        names = list(msg.name)
        positions = msg.position
        stamp = stamp_to_float(msg.header.stamp)
    except (AttributeError, TypeError, ValueError):
        return 'not a JointState'
    if drum_joint not in names:
        shown = ', '.join(names[:5]) + (', ...' if len(names) > 5 else '')
        return f'no joint {drum_joint!r} (joints: [{shown}])'
    index = names.index(drum_joint)
    if len(positions) != len(names):
        return f'{len(positions)} positions for {len(names)} joint names'
    try:
        angle = float(positions[index])
    except (TypeError, ValueError):
        return 'position is not a number'
    if not math.isfinite(angle):
        return f'angle of {drum_joint!r} is not finite ({angle})'
    if not math.isfinite(stamp):
        return 'stamp is not finite'
    return stamp, angle


def image_bytes(data: Any) -> np.ndarray:
    """The data field as a flat uint8 array (array.array, bytes, list or numpy)."""
    if isinstance(data, np.ndarray):
        if data.dtype == np.uint8 and data.ndim == 1:   # rosbags' messages: as they are
            return data
        return data.reshape(-1).astype(np.uint8, copy=False)
    try:
        return np.frombuffer(data, dtype=np.uint8)
    except (TypeError, ValueError):
        return np.asarray(list(data), dtype=np.uint8)


def image_to_readings(msg: Any, sensors: int) -> tuple[float, np.ndarray] | str:
    """(stamp, readings) from a sensor_msgs/Image of the mast sensors, or why it is unusable.

    The image is one column, row 0 = the lowest sensor (sensor 1). rgb8/bgr8 give raw
    readings of shape (sensors, 3) uint8 RGB; mono8 gives colour class ids, shape (sensors,),
    0 = no mark.
    """
    try:
        height = int(msg.height)
        width = int(msg.width)
        step = int(msg.step)
        encoding = str(msg.encoding).lower()
        stamp = stamp_to_float(msg.header.stamp)
        data = image_bytes(msg.data)
    except (AttributeError, TypeError, ValueError, OverflowError):
        return 'not an Image'
    if height != sensors or width != 1:
        return f'image is {height}x{width}, expected {sensors}x1 (one row per sensor)'
    channels = RGB_ENCODINGS.get(encoding) or CLASS_ENCODINGS.get(encoding)
    if channels is None:
        return f'encoding {msg.encoding!r} is not rgb8, bgr8 or mono8'
    if step < channels * width:
        return f'step {step} is below {channels * width} bytes per row'
    if data.size < step * (height - 1) + channels * width:
        return f'{data.size} data bytes for {height} rows of step {step}'
    if not math.isfinite(stamp):
        return 'stamp is not finite'
    if step == channels:  # packed rows (the usual case): a plain reshape is much cheaper
        rows = data[:height * channels].reshape(height, channels)
    else:
        rows = np.lib.stride_tricks.as_strided(data, shape=(height, channels),
                                               strides=(step, 1))
    if channels == 1:
        return stamp, rows[:, 0].copy()
    readings = rows.copy()
    if encoding == 'bgr8':
        readings = readings[:, ::-1].copy()
    return stamp, readings
