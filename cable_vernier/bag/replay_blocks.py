"""A block of a bag's messages of one topic, decoded and converted into the core's inputs for
replay, with arrays where the messages allow it.

Messages of a topic that share one layout (every byte the same but the stamp and the
numbers: same joint names, same image size and encoding) are read as arrays
(``fast_cdr.joint_state_layouts`` / ``image_layouts``) and converted with the per-message
conversions' own functions (``pipeline.conversions.joint_index``, ``image_channels``,
``readings_of``): the checks once per layout, the numbers as arrays. Anything else is decoded
one by one (fast_cdr or rosbags) and goes through ``joint_state_to_angle`` /
``image_to_readings`` themselves. Either way a message gives what the per-message conversion
gives: the same reason for a bad one, the same floats for a good one.

The result is per message, in the topic's storage order, as plain lists: replay then feeds
each message to the node's pipeline (``pipeline.winch.WinchPipeline``) one by one.
"""
from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from cable_vernier.bag.fast_cdr import image_layouts, joint_state_layouts
from cable_vernier.pipeline.conversions import (angle_not_finite, image_channels,
                                                image_to_readings, joint_index,
                                                joint_state_to_angle, readings_of,
                                                stamp_seconds)

UNDECODABLE = -1        # per-message status: the bytes do not decode
OK = 0
BAD = 1                 # decodes, but the conversion refuses it (``result`` is the reason)


def header_of(msg: Any) -> tuple[int, int, str]:
    """(sec, nanosec, frame_id) of a decoded message's header."""
    header = msg.header
    return int(header.stamp.sec), int(header.stamp.nanosec), header.frame_id


def place(target: list[Any], index: list[int], items: Any) -> None:
    """target[index[j]] = the j-th of ``items``; a slice when ``index`` is all of target in
    order (one layout, the usual case)."""
    n = len(index)
    if n == len(target) and (n == 0 or (index[0] == 0 and index[-1] == n - 1)):
        target[:] = items     # index is sorted and unique: 0 .. n-1
        if len(target) != n:
            raise ValueError(f'{len(target)} items placed for {n} messages')
    else:
        for i, item in zip(index, items):
            target[i] = item


class Converted:
    """One topic's messages of a block converted for one use: per message ``status`` (OK /
    BAD / UNDECODABLE), ``result`` (what the conversion returns: (stamp, value) or the reason
    why not) and ``header`` ((sec, nanosec, frame_id), None unless OK)."""

    __slots__ = ('status', 'result', 'header')

    def __init__(self, status: list[int], result: list[Any], header: list[Any]) -> None:
        self.status = status
        self.result = result
        self.header = header


class TopicBlock:
    """A topic's messages in a block: layouts decoded as arrays, the rest one by one."""

    def __init__(self, bag: Any, topic: str, timestamps: list[int], data: list[bytes]
                 ) -> None:
        self.topic = topic
        self.timestamps = timestamps
        msgtype = bag.topics[topic].msgtype
        self.layouts: list[Any] = []
        rest = list(range(len(data)))
        if bag.has_fast_decoder(msgtype):
            split = joint_state_layouts if msgtype.endswith('/JointState') else image_layouts
            self.layouts, rest = split(data, bag.typestore.max_sequence_length)
        decode = bag.decoder(topic, msgtype)
        self.messages: list[tuple[int, Any]] = []      # (index in topic, message)
        self.undecodable: list[tuple[int, str]] = []   # (index in topic, exception name)
        for i in rest:
            try:
                self.messages.append((i, decode(data[i])))
            except Exception as exc:  # a damaged message: counted, like a bad input
                self.undecodable.append((i, type(exc).__name__))

    def columns(self) -> tuple[list[int], list[Any], list[Any]]:
        """(status, result, header) per message of the block, to fill: the undecodable ones
        already marked with their reason."""
        n = len(self.timestamps)
        status, result, header = [OK] * n, [None] * n, [None] * n
        for i, name in self.undecodable:
            status[i] = UNDECODABLE
            result[i] = f'{self.topic} at {self.timestamps[i]} ns does not decode: {name}'
        return status, result, header

    @staticmethod
    def _stamps(layout: Any) -> np.ndarray:
        return stamp_seconds(layout.sec.astype(np.float64), layout.nanosec.astype(np.float64))

    def angles(self, joint: str, single_name: bool = False) -> Converted:
        """``joint_state_to_angle`` of every message; ``single_name``: the truth's rule (a
        message with one joint name is that joint, whatever its name)."""
        status, result, header = self.columns()
        for layout in self.layouts:
            _, _, frame_id, names, arrays = layout.fields
            index = layout.index.tolist()
            name = joint
            if single_name and joint not in names and len(names) == 1:
                name = names[0]
            offset, count = arrays[0]
            where = joint_index(names, count, name)
            if isinstance(where, str):
                for i in index:
                    status[i] = BAD
                    result[i] = where
                continue
            column = layout.float64(offset, count)[:, where]
            values = column.tolist()
            stamps = self._stamps(layout).tolist()
            if np.isfinite(column).all():   # the usual case: every message of the layout
                place(result, index, zip(stamps, values))
                place(header, index, zip(layout.sec.tolist(), layout.nanosec.tolist(),
                                         itertools.repeat(frame_id)))
                continue
            for i, stamp, value, sec, nanosec in zip(index, stamps, values, layout.sec.tolist(),
                                                     layout.nanosec.tolist()):
                if math.isfinite(value):
                    result[i] = (stamp, value)
                    header[i] = (sec, nanosec, frame_id)
                else:
                    status[i] = BAD
                    result[i] = angle_not_finite(name, value)
        for i, msg in self.messages:
            converted = joint_state_to_angle(msg, joint)
            if single_name and isinstance(converted, str) and len(msg.name) == 1:
                converted = joint_state_to_angle(msg, msg.name[0])
            result[i] = converted
            if isinstance(converted, str):
                status[i] = BAD
            else:
                header[i] = header_of(msg)
        return Converted(status, result, header)

    def readings(self, sensors: int) -> Converted:
        """``image_to_readings`` of every message."""
        status, result, header = self.columns()
        for layout in self.layouts:
            _, _, frame_id, height, width, encoding, _, step, offset, count = layout.fields
            index = layout.index.tolist()
            channels = image_channels(height, width, step, encoding, count, sensors)
            if isinstance(channels, str):
                for i in index:
                    status[i] = BAD
                    result[i] = channels
                continue
            rows = readings_of(layout.uint8(offset, count), height, step, channels, encoding)
            place(result, index, zip(self._stamps(layout).tolist(), rows))
            place(header, index, zip(layout.sec.tolist(), layout.nanosec.tolist(),
                                     itertools.repeat(frame_id)))
        for i, msg in self.messages:
            converted = image_to_readings(msg, sensors)
            result[i] = converted
            if isinstance(converted, str):
                status[i] = BAD
            else:
                header[i] = header_of(msg)
        return Converted(status, result, header)

    def first_positions(self) -> Converted:
        """The first position of every message that has one (the recorded cable_length):
        ``result`` (stamp ns, position[0]), status BAD for a message without a position."""
        status, result, header = self.columns()
        for layout in self.layouts:
            offset, count = layout.fields[4][0]
            index = layout.index.tolist()
            if not count:
                for i in index:
                    status[i] = BAD
                continue
            ns = (layout.sec * 1_000_000_000 + layout.nanosec).tolist()
            for i, stamp, value in zip(index, ns, layout.float64(offset, count)[:, 0].tolist()):
                result[i] = (stamp, value)
        for i, msg in self.messages:
            if len(msg.position):
                result[i] = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                             float(msg.position[0]))
            else:
                status[i] = BAD
        return Converted(status, result, header)
