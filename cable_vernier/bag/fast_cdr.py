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


def _doubles(raw: bytes, n: int, pos: int, max_sequence: int) -> tuple[int, int] | None:
    """(offset, count) of a float64 sequence at ``pos``, or None."""
    pos = (pos + 3) & -4
    if pos + 4 > n:
        return None
    (count,) = _UINT32.unpack_from(raw, pos)
    pos += 4
    if pos + 8 * count > n or count > max_sequence:   # rosbags' check_sequence
        return None
    if count:
        pos = ((pos + 3) & -8) + 4
        if pos + 8 * count > n:
            return None
    return pos, count


def parse_joint_state(raw: bytes, max_sequence: int = _DEFAULT_MAX_SEQUENCE
                      ) -> tuple[int, int, str, list[str], tuple[tuple[int, int], ...]] | None:
    """(sec, nanosec, frame_id, names, ((offset, count) of position, velocity, effort)) of
    a JointState's CDR bytes, or None when not recognised exactly (see the module doc)."""
    n = len(raw)
    unpack_uint32 = _UINT32.unpack_from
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
        arrays = []
        for _ in range(3):
            found = _doubles(raw, n, pos, max_sequence)
            if found is None:
                return None
            arrays.append(found)
            pos = found[0] + 8 * found[1]
    except (UnicodeDecodeError, struct.error, ValueError):
        return None
    if pos + 3 < n:   # rosbags: 'CDR message size mismatch'
        return None
    return sec, nanosec, frame_id, names, tuple(arrays)


def make_joint_state_decoder(classes: dict[str, Any], max_sequence: int = _DEFAULT_MAX_SEQUENCE
                             ) -> Callable[[bytes], Any]:
    """bytes -> rosbags sensor_msgs/JointState, or None when not recognised exactly."""
    joint_state = classes[JOINT_STATE]
    header_cls = classes['std_msgs/msg/Header']
    time_cls = classes['builtin_interfaces/msg/Time']
    frombuffer = np.frombuffer

    def decode(raw: bytes) -> Any:
        if type(raw) is not bytes:
            raw = bytes(raw)
        parsed = parse_joint_state(raw, max_sequence)
        if parsed is None:
            return None
        sec, nanosec, frame_id, names, arrays = parsed
        position, velocity, effort = (frombuffer(raw, _FLOAT64, count, offset)
                                      for offset, count in arrays)
        return joint_state(header_cls(time_cls(sec, nanosec), frame_id), names, position,
                           velocity, effort)

    return decode


def parse_image(raw: bytes, max_sequence: int = _DEFAULT_MAX_SEQUENCE
                ) -> tuple[int, int, str, int, int, str, int, int, int, int] | None:
    """(sec, nanosec, frame_id, height, width, encoding, is_bigendian, step, data offset,
    data size) of an Image's CDR bytes, or None when not recognised exactly."""
    n = len(raw)
    try:
        head = _header(raw, n)
        if head is None:
            return None
        sec, nanosec, frame_id, pos = head
        pos = (pos + 3) & -4
        if pos + 12 > n:
            return None
        height, width = _IMAGE_SIZE.unpack_from(raw, pos)
        (size,) = _UINT32.unpack_from(raw, pos + 8)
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
        (step,) = _UINT32.unpack_from(raw, pos)
        (count,) = _UINT32.unpack_from(raw, pos + 4)
        pos += 8
        if pos + count > n or count > max_sequence:
            return None
    except (UnicodeDecodeError, struct.error, ValueError):
        return None
    if pos + count + 3 < n:
        return None
    return sec, nanosec, frame_id, height, width, encoding, is_bigendian, step, pos, count


def make_image_decoder(classes: dict[str, Any], max_sequence: int = _DEFAULT_MAX_SEQUENCE
                       ) -> Callable[[bytes], Any]:
    """bytes -> rosbags sensor_msgs/Image, or None when not recognised exactly."""
    image = classes[IMAGE]
    header_cls = classes['std_msgs/msg/Header']
    time_cls = classes['builtin_interfaces/msg/Time']
    frombuffer = np.frombuffer

    def decode(raw: bytes) -> Any:
        if type(raw) is not bytes:
            raw = bytes(raw)
        parsed = parse_image(raw, max_sequence)
        if parsed is None:
            return None
        sec, nanosec, frame_id, height, width, encoding, is_bigendian, step, pos, count = \
            parsed
        return image(header_cls(time_cls(sec, nanosec), frame_id), height, width, encoding,
                     is_bigendian, step, frombuffer(raw, _UINT8, count, pos))

    return decode


class Layout:
    """Messages of one connection that share every byte but their stamp and numbers (same
    length, names, sizes, encoding...), decoded together as arrays.

    ``index``: their positions in the list given; ``sec``/``nanosec``: header stamps;
    ``fields``: what the parser gave for the first of them (the same for all: only stamp
    and number bytes may differ); ``payload``: (messages, bytes) uint8 rows of the numbers.
    """

    __slots__ = ('index', 'sec', 'nanosec', 'fields', 'rows')

    def __init__(self, index: np.ndarray, sec: np.ndarray, nanosec: np.ndarray,
                 fields: tuple, rows: np.ndarray) -> None:
        self.index = index
        self.sec = sec
        self.nanosec = nanosec
        self.fields = fields
        self.rows = rows

    def float64(self, offset: int, count: int) -> np.ndarray:
        """(messages, count) float64 at ``offset`` of every message."""
        return self.rows[:, offset:offset + 8 * count].copy().view('<f8')

    def uint8(self, offset: int, count: int) -> np.ndarray:
        return self.rows[:, offset:offset + count]


def _varying(n: int, spans: list[tuple[int, int]]) -> np.ndarray:
    """Byte mask of a message of ``n`` bytes: True where messages of one layout may differ
    (the stamp, and the given (offset, size) spans of numbers)."""
    mask = np.zeros(n, dtype=bool)
    mask[4:12] = True
    for offset, size in spans:
        mask[offset:offset + size] = True
    return mask


def group_layouts(data: list[bytes], parse: Callable[[bytes], Any],
                  spans: Callable[[Any], list[tuple[int, int]]], max_layouts: int = 4
                  ) -> tuple[list[Layout], list[int]]:
    """Split messages into layouts (see :class:`Layout`) and the rest, which the caller
    decodes one by one. A message joins a layout only when every byte outside the stamp and
    the numbers equals the first message's, so parsing it would give the same fields."""
    layouts: list[Layout] = []
    rest: list[int] = []
    if not data:
        return layouts, rest
    sizes = np.fromiter(map(len, data), dtype=np.int64, count=len(data))
    for size in np.unique(sizes).tolist():
        members = np.flatnonzero(sizes == size)
        if members.size == len(data):
            rows = np.frombuffer(b''.join(data), dtype=np.uint8).reshape(len(data), size)
        else:
            rows = np.frombuffer(b''.join([data[i] for i in members.tolist()]),
                                 dtype=np.uint8).reshape(members.size, size)
        tries = 0
        while members.size:
            first = data[int(members[0])]
            parsed = parse(first if type(first) is bytes else bytes(first)) \
                if tries < max_layouts else None
            tries += 1
            if parsed is None:
                if tries > max_layouts:
                    rest += members.tolist()
                    break
                rest.append(int(members[0]))
                members = members[1:]
                rows = rows[1:]
                continue
            fixed = ~_varying(size, spans(parsed))
            same = (rows[:, fixed] == rows[0, fixed]).all(axis=1)
            mine = rows if same.all() else rows[same]
            stamp = mine[:, 4:12].copy()
            layouts.append(Layout(members[same], stamp[:, :4].copy().view('<i4')[:, 0]
                                  .astype(np.int64),
                                  stamp[:, 4:].copy().view('<u4')[:, 0].astype(np.int64),
                                  parsed, mine))
            members = members[~same]
            rows = rows[~same]
    rest.sort()
    return layouts, rest


def joint_state_layouts(data: list[bytes], max_sequence: int = _DEFAULT_MAX_SEQUENCE
                        ) -> tuple[list[Layout], list[int]]:
    """JointState messages by layout (fields: parse_joint_state's) and the rest."""
    if sys.byteorder != 'little':
        return [], list(range(len(data)))
    return group_layouts(data, lambda raw: parse_joint_state(raw, max_sequence),
                         lambda f: [(offset, 8 * count) for offset, count in f[4]])


def image_layouts(data: list[bytes], max_sequence: int = _DEFAULT_MAX_SEQUENCE
                  ) -> tuple[list[Layout], list[int]]:
    """Image messages by layout (fields: parse_image's) and the rest."""
    if sys.byteorder != 'little':
        return [], list(range(len(data)))
    return group_layouts(data, lambda raw: parse_image(raw, max_sequence),
                         lambda f: [(f[8], f[9])])


class JointStateEncoder:
    """Little-endian CDR of sensor_msgs/JointState messages that share a frame_id, joint names
    and array sizes, byte for byte what rosbags' ``serialize_cdr`` writes (zero padding): the
    bytes are built once with zeros, then each message is its stamp and numbers packed in at
    their offsets. Raises (struct.error, UnicodeEncodeError, ...) where rosbags would too."""

    def __init__(self, frame_id: str, names: list[str], counts: tuple[int, int, int]) -> None:
        out = bytearray(b'\x00\x01\x00\x00')
        out += _STAMP_STRING.pack(0, 0, len(frame_id.encode()) + 1)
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
        spans = []
        for count in counts:
            out += bytes(-len(out) & 3)
            out += _UINT32.pack(count)
            if count:
                out += bytes(-(len(out) - 4) & 7)
            spans.append((len(out), count))
            out += bytes(8 * count)
        self.template = bytes(out)
        self.counts = tuple(counts)
        (p, n_p), (v, n_v), (e, n_e) = spans
        # the message as pieces: fixed bytes between the packed stamp and numbers
        t = self.template
        self.pieces = (t[:4], t[12:p], t[p + 8 * n_p:v], t[v + 8 * n_v:e], t[e + 8 * n_e:])
        self.numbers = struct.Struct(f'<{n_p}d'), struct.Struct(f'<{n_v}d'), \
            struct.Struct(f'<{n_e}d')

    def encode(self, sec: int, nanosec: int, position: Any, velocity: Any, effort: Any
               ) -> bytes:
        """One message; the arrays must have this encoder's sizes."""
        if (len(position), len(velocity), len(effort)) != self.counts:
            raise ValueError('array sizes differ from the encoder\'s')
        head, a, b, c, tail = self.pieces
        pack_p, pack_v, pack_e = self.numbers
        return b''.join((head, _SEC_NANOSEC.pack(sec, nanosec), a, pack_p.pack(*position), b,
                         pack_v.pack(*velocity), c, pack_e.pack(*effort), tail))


_SEC_NANOSEC = struct.Struct('<iI')


class CableLengthEncoder:
    """The one encoder of ``cable_length`` (name [cable], position [length m], velocity
    [m/s], no effort) and ``cable_length_sigma`` (position [sigma m]) messages, for the node
    and for replay's output bag: a JointStateEncoder per frame_id (the joint_states sample's,
    which a length carries), made on first use."""

    def __init__(self, cable_name: str) -> None:
        self.cable_name = cable_name
        self.encoders: dict[tuple[str, int], JointStateEncoder] = {}

    def _encoder(self, frame_id: str, velocities: int) -> JointStateEncoder:
        key = (frame_id, velocities)
        encoder = self.encoders.get(key)
        if encoder is None:
            encoder = self.encoders[key] = JointStateEncoder(
                frame_id, [self.cable_name], (1, velocities, 0))
        return encoder

    def length(self, sec: int, nanosec: int, frame_id: str, length: float,
               velocity: float) -> bytes:
        return self._encoder(frame_id, 1).encode(sec, nanosec, (length,), (velocity,), ())

    def sigma(self, sec: int, nanosec: int, frame_id: str, sigma: float) -> bytes:
        return self._encoder(frame_id, 0).encode(sec, nanosec, (sigma,), (), ())


def encode_joint_state(sec: int, nanosec: int, frame_id: str, names: list[str],
                       position: Any, velocity: Any, effort: Any) -> bytes:
    """Little-endian CDR of one sensor_msgs/JointState (see :class:`JointStateEncoder`)."""
    arrays = []
    for values in (position, velocity, effort):
        if isinstance(values, np.ndarray):
            if values.ndim != 1:
                raise ValueError('not a sequence')
            values = values.astype(np.float64, copy=False).tolist()
        arrays.append(values)
    encoder = JointStateEncoder(frame_id, names, tuple(len(v) for v in arrays))
    return encoder.encode(sec, nanosec, *arrays)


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
