"""Fast CDR decoding of the two types replay reads at kHz rates: sensor_msgs/JointState and
sensor_msgs/Image (little-endian CDR, ROS 2 Jazzy layout).

rosbags' generic deserializer costs several microseconds per message, which at 1 kHz encoder +
1 kHz colour readings is most of a replay's time. These decoders parse exactly the same bytes
the same way (rosbags' alignment rules, string and sequence checks, its size-mismatch rule)
and build rosbags' own message classes, so a decoded message is indistinguishable from
rosbags'. Anything they do not recognise exactly (big-endian data, a check that fails, bytes
out of range, a string that is not UTF-8) returns None, and the caller falls back to rosbags,
which then gives its value or its error: never a different value, never a new error.
``test/test_bag_fast_cdr.py`` checks them field by field against rosbags on fuzzed messages
serialized by rosbags and by rclpy, and on damaged bytes.
"""
from __future__ import annotations

import functools
import struct
import sys
from typing import Any, Callable

import numpy as np
from rosbags.typesys import get_typestore, Stores

JOINT_STATE = 'sensor_msgs/msg/JointState'
IMAGE = 'sensor_msgs/msg/Image'

_STAMP_STRING = struct.Struct('<iII')     # header.stamp.sec, .nanosec, frame_id length
_UINT32 = struct.Struct('<I')
_IMAGE_SIZE = struct.Struct('<II')        # height, width
_FLOAT64 = np.dtype(np.float64)
_UINT8 = np.dtype(np.uint8)
# rosbags' typestore limit for sequence counts (Typestore(max_sequence_length=...)).
_DEFAULT_MAX_SEQUENCE = 2 ** 32 - 1

# Offsets below are absolute in the raw bytes; CDR alignment counts from the end of the
# 4-byte encapsulation header, hence the "+ 4" in the 8-byte alignment.


def _header(raw: bytes, n: int) -> tuple[int, int, str, int] | None:
    """(sec, nanosec, frame_id, position after frame_id) of a std_msgs/Header at offset 4."""
    if n < 16 or raw[0] != 0 or raw[1] != 1:   # little-endian CDR only
        return None
    sec, nanosec, size = _STAMP_STRING.unpack_from(raw, 4)
    end = 16 + size
    if size < 1 or end > n or raw[end - 1] != 0:
        return None
    return sec, nanosec, raw[16:end - 1].decode(), end


def make_joint_state_decoder(classes: dict[str, Any], max_sequence: int = _DEFAULT_MAX_SEQUENCE
                             ) -> Callable[[bytes], Any]:
    """bytes -> rosbags sensor_msgs/JointState, or None when not recognised exactly."""
    joint_state = classes[JOINT_STATE]
    header_cls = classes['std_msgs/msg/Header']
    time_cls = classes['builtin_interfaces/msg/Time']
    unpack_uint32 = _UINT32.unpack_from
    frombuffer = np.frombuffer

    def doubles(raw: bytes, n: int, pos: int) -> tuple[Any, int] | None:
        pos = (pos + 3) & -4
        if pos + 4 > n:
            return None
        (count,) = unpack_uint32(raw, pos)
        pos += 4
        if pos + 8 * count > n or count > max_sequence:   # rosbags' check_sequence
            return None
        if count:
            pos = ((pos + 3) & -8) + 4
            if pos + 8 * count > n:
                return None
        return frombuffer(raw, _FLOAT64, count, pos), pos + 8 * count

    def decode(raw: bytes) -> Any:
        if type(raw) is not bytes:
            raw = bytes(raw)
        n = len(raw)
        try:
            head = _header(raw, n)
            if head is None:
                return None
            sec, nanosec, frame_id, pos = head
            pos = (pos + 3) & -4
            if pos + 4 > n:
                return None
            (count,) = unpack_uint32(raw, pos)
            pos += 4
            if pos + 5 * count > n or count > max_sequence:
                return None
            names = []
            for _ in range(count):
                pos = (pos + 3) & -4
                if pos + 4 > n:
                    return None
                (size,) = unpack_uint32(raw, pos)
                end = pos + 4 + size
                if size < 1 or end > n or raw[end - 1] != 0:
                    return None
                names.append(raw[pos + 4:end - 1].decode())
                pos = end
            found = doubles(raw, n, pos)
            if found is None:
                return None
            position, pos = found
            found = doubles(raw, n, pos)
            if found is None:
                return None
            velocity, pos = found
            found = doubles(raw, n, pos)
            if found is None:
                return None
            effort, pos = found
        except (UnicodeDecodeError, struct.error, ValueError):
            return None
        if pos + 3 < n:   # rosbags: 'CDR message size mismatch'
            return None
        return joint_state(header_cls(time_cls(sec, nanosec), frame_id), names, position,
                           velocity, effort)

    return decode


def make_image_decoder(classes: dict[str, Any], max_sequence: int = _DEFAULT_MAX_SEQUENCE
                       ) -> Callable[[bytes], Any]:
    """bytes -> rosbags sensor_msgs/Image, or None when not recognised exactly."""
    image = classes[IMAGE]
    header_cls = classes['std_msgs/msg/Header']
    time_cls = classes['builtin_interfaces/msg/Time']
    unpack_uint32 = _UINT32.unpack_from
    unpack_size = _IMAGE_SIZE.unpack_from
    frombuffer = np.frombuffer

    def decode(raw: bytes) -> Any:
        if type(raw) is not bytes:
            raw = bytes(raw)
        n = len(raw)
        try:
            head = _header(raw, n)
            if head is None:
                return None
            sec, nanosec, frame_id, pos = head
            pos = (pos + 3) & -4
            if pos + 12 > n:
                return None
            height, width = unpack_size(raw, pos)
            (size,) = unpack_uint32(raw, pos + 8)
            pos += 8
            end = pos + 4 + size
            if size < 1 or end > n or raw[end - 1] != 0:
                return None
            encoding = raw[pos + 4:end - 1].decode()
            if end + 1 > n:
                return None
            is_bigendian = raw[end]
            pos = (end + 1 + 3) & -4
            if pos + 8 > n:
                return None
            (step,) = unpack_uint32(raw, pos)
            (count,) = unpack_uint32(raw, pos + 4)
            pos += 8
            if pos + count > n or count > max_sequence:
                return None
            data = frombuffer(raw, _UINT8, count, pos)
            pos += count
        except (UnicodeDecodeError, struct.error, ValueError):
            return None
        if pos + 3 < n:
            return None
        return image(header_cls(time_cls(sec, nanosec), frame_id), height, width, encoding,
                     is_bigendian, step, data)

    return decode


def encode_joint_state(sec: int, nanosec: int, frame_id: str, names: list[str],
                       position: Any, velocity: Any, effort: Any) -> bytes:
    """Little-endian CDR of a sensor_msgs/JointState, byte for byte what rosbags'
    ``serialize_cdr`` writes (zero padding), for replay's cable_length output. Raises
    (struct.error, UnicodeEncodeError, ...) where rosbags would too or could differ; callers
    fall back to rosbags."""
    out = bytearray(b'\x00\x01\x00\x00')
    out += _STAMP_STRING.pack(sec, nanosec, len(frame_id.encode()) + 1)
    out += frame_id.encode()
    out += b'\x00'
    out += bytes(-len(out) & 3)
    out += _UINT32.pack(len(names))
    for name in names:
        out += bytes(-len(out) & 3)
        data = name.encode()
        out += _UINT32.pack(len(data) + 1)
        out += data
        out += b'\x00'
    for values in (position, velocity, effort):
        if isinstance(values, np.ndarray):
            if values.ndim != 1:
                raise ValueError('not a sequence')
            packed = values.astype('<f8', copy=False).tobytes()
        else:   # a short tuple or list of floats (replay's one length)
            packed = struct.pack(f'<{len(values)}d', *values)
        out += bytes(-len(out) & 3)
        out += _UINT32.pack(len(packed) // 8)
        if packed:
            out += bytes(-(len(out) - 4) & 7)
            out += packed
    return bytes(out)


def fast_decoder(msgtype: str, typestore: Any) -> Callable[[bytes], Any] | None:
    """The fast decoder for ``msgtype`` with ``typestore``'s classes, or None (no fast path:
    another type, a big-endian host, or a typestore whose definition of the type differs from
    Jazzy's)."""
    if sys.byteorder != 'little':
        return None
    makers = {JOINT_STATE: make_joint_state_decoder, IMAGE: make_image_decoder}
    maker = makers.get(msgtype)
    if maker is None or typestore.fielddefs.get(msgtype) != _jazzy_fields()[msgtype]:
        return None
    return maker(typestore.types, typestore.max_sequence_length)


@functools.lru_cache(maxsize=1)
def _jazzy_fields() -> dict[str, Any]:
    store = get_typestore(Stores.ROS2_JAZZY)
    return {t: store.fielddefs[t] for t in (JOINT_STATE, IMAGE)}
