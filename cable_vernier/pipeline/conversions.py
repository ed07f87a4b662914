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


def stamp_seconds(sec: Any, nanosec: Any) -> Any:
    """Seconds from (sec, nanosec): floats, or float64 arrays of many stamps (the same
    operations, so the same floats)."""
    return sec + nanosec * 1e-9


def stamp_to_float(stamp: Any) -> float:
    """builtin_interfaces/Time (rclpy or rosbags) -> float seconds."""
    return stamp_seconds(float(stamp.sec), float(stamp.nanosec))


def float_to_stamp(seconds: float) -> tuple[int, int]:
    """Float seconds -> (sec, nanosec) with nanosec in [0, 1e9)."""
    nanoseconds = int(round(seconds * 1e9))
    return nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000


# The checks below depend only on a message's layout (joint names and how many positions;
# image size, encoding and step), so replay runs them once for many messages of one layout
# and the per-message conversions call the same functions.

def joint_index(names: list[str], positions: int, drum_joint: str) -> int | str:
    """Where ``drum_joint`` is in a JointState with these names and this many positions, or
    why such a message is unusable."""
    if drum_joint not in names:
        shown = ', '.join(names[:5]) + (', ...' if len(names) > 5 else '')
        return f'no joint {drum_joint!r} (joints: [{shown}])'
    if positions != len(names):
        return f'{positions} positions for {len(names)} joint names'
    return names.index(drum_joint)


def angle_not_finite(drum_joint: str, angle: float) -> str:
    return f'angle of {drum_joint!r} is not finite ({angle})'


def joint_state_to_angle(msg: Any, drum_joint: str) -> tuple[float, float] | str:
    """(stamp, drum angle in rad) from a sensor_msgs/JointState, or why it is unusable."""
    try:
        names = list(msg.name)
        positions = msg.position
        stamp = stamp_to_float(msg.header.stamp)
    except (AttributeError, TypeError, ValueError):
        return 'not a JointState'
    index = joint_index(names, len(positions), drum_joint)
    if isinstance(index, str):
        return index
    try:
        angle = float(positions[index])
    except (TypeError, ValueError):
        return 'position is not a number'
    if not math.isfinite(angle):
        return angle_not_finite(drum_joint, angle)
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


def image_channels(height: int, width: int, step: int, encoding: str, size: int,
                   sensors: int) -> int | str:
    """Bytes per pixel of a color_readings Image of this layout (``size`` data bytes), or why
    such a message is unusable."""
    if height != sensors or width != 1:
        return f'image is {height}x{width}, expected {sensors}x1 (one row per sensor)'
    channels = RGB_ENCODINGS.get(encoding.lower()) or CLASS_ENCODINGS.get(encoding.lower())
    if channels is None:
        return f'encoding {encoding!r} is not rgb8, bgr8 or mono8'
    if step < channels * width:
        return f'step {step} is below {channels * width} bytes per row'
    if size < step * (height - 1) + channels * width:
        return f'{size} data bytes for {height} rows of step {step}'
    return channels


def readings_of(data: np.ndarray, height: int, step: int, channels: int, encoding: str
                ) -> np.ndarray:
    """Readings of many images of one layout: ``data`` (images, bytes) uint8 -> (images,
    height, 3) RGB rows, or (images, height) colour ids for mono8 (a new array)."""
    if step == channels:  # packed rows (the usual case): a plain reshape is much cheaper
        rows = data[:, :height * channels].reshape(data.shape[0], height, channels)
    else:
        rows = data[:, (np.arange(height) * step)[:, None] + np.arange(channels)]
    if channels == 1:
        return rows[:, :, 0].copy()
    if encoding.lower() == 'bgr8':
        return rows[:, :, ::-1].copy()
    return rows.copy()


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
        encoding = str(msg.encoding)
        stamp = stamp_to_float(msg.header.stamp)
        data = image_bytes(msg.data)
    except (AttributeError, TypeError, ValueError, OverflowError):
        return 'not an Image'
    channels = image_channels(height, width, step, encoding, data.size, sensors)
    if isinstance(channels, str):
        return channels
    if not math.isfinite(stamp):
        return 'stamp is not finite'
    return stamp, readings_of(data[None, :step * (height - 1) + channels], height, step,
                              channels, encoding)[0]
