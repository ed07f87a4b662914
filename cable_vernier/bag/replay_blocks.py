"""Replay in blocks of messages: the same outputs as ``Replay.run_per_message`` (the node's
per-message path), computed with arrays where the messages allow it.

For each block of a few thousand messages (cut where the bag pauses, like the node's flush
timer):

- decoding: the messages of a topic that share one layout (every byte the same but the stamp
  and the numbers: same joint names, same image size and encoding) are read as arrays
  (``fast_cdr.joint_state_layouts`` / ``image_layouts``); anything else goes through the
  per-message decoder (fast_cdr or rosbags), so every bad message gives the same diagnostic;
- conversions: ``joint_state_to_angle`` / ``image_to_readings`` done once per layout (their
  checks depend only on the layout) and as arrays for the stamps, angles and rows;
- order: ``core.input_order.BatchOrder``, StampOrder's rule on plain numbers;
- estimator: ``LengthEstimator.feed`` over the released inputs (the per-input path for
  anything but quiet tracking);
- outputs: the same lengths, events and diagnostics, written in the same order with the same
  receive times, the diagnostics with the counters of the message that triggered them.

``test/test_bag_replay_blocks.py`` compares this with the per-message replay message for
message (lengths as floats, counters, reports and output bags).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from cable_vernier.bag.fast_cdr import (encode_joint_state, image_layouts, joint_state_layouts,
                                        parse_joint_state)
from cable_vernier.core.input_order import BatchOrder, COLOURS, ENCODER
from cable_vernier.pipeline.conversions import (CLASS_ENCODINGS, image_to_readings,
                                                joint_state_to_angle, RGB_ENCODINGS)

BLOCK = 8192            # messages read at once
UNDECODABLE = -1        # per-message status: the bytes do not decode
OK = 0
BAD = 1                 # decodes, but the conversion refuses it (reason kept)


def copy_header(out: Any, i: int, msg: Any) -> None:
    """The header of a message decoded one by one into row ``i`` of a decoded block (a
    malformed header leaves the row's defaults: its conversion has reported it)."""
    try:
        out.sec[i] = int(msg.header.stamp.sec)
        out.nanosec[i] = int(msg.header.stamp.nanosec)
        out.frame[i] = msg.header.frame_id
    except (AttributeError, TypeError, ValueError, OverflowError):
        pass


class Converted:
    """One topic's messages of a block, converted for one winch (or one truth/recorded use):
    ``positions`` in the block, ``status`` (OK / BAD / UNDECODABLE), ``reason`` per message
    (None when OK), ``stamp`` (s), ``value`` (angle array, or colour rows: an array or a
    list), header ``sec``/``nanosec``/``frame`` (frame ids per message)."""

    __slots__ = ('positions', 'status', 'reason', 'stamp', 'value', 'sec', 'nanosec', 'frame')

    def __init__(self, m: int) -> None:
        self.positions = np.zeros(m, dtype=np.int64)
        self.status = np.zeros(m, dtype=np.int8)
        self.reason: list[str | None] = [None] * m
        self.stamp = np.zeros(m)
        self.value: Any = None
        self.sec = np.zeros(m, dtype=np.int64)
        self.nanosec = np.zeros(m, dtype=np.int64)
        self.frame: list[str] = [''] * m


class TopicBlock:
    """A topic's messages in a block: layouts decoded as arrays, the rest one by one."""

    def __init__(self, replay: Any, topic: str, positions: list[int], timestamps: list[int],
                 data: list[bytes]) -> None:
        bag = replay.bag
        self.topic = topic
        self.positions = np.asarray(positions, dtype=np.int64)
        self.timestamps = timestamps
        msgtype = bag.topics[topic].msgtype
        self.msgtype = msgtype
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

    def undecodable_reason(self, i: int, name: str) -> str:
        return f'{self.topic} at {self.timestamps[i]} ns does not decode: {name}'

    def _base(self) -> Converted:
        out = Converted(len(self.positions))
        out.positions = self.positions
        for i, name in self.undecodable:
            out.status[i] = UNDECODABLE
            out.reason[i] = self.undecodable_reason(i, name)
        return out

    # --- joint states ---------------------------------------------------------------
    def angles(self, joint: str, single_name: bool = False) -> Converted:
        """joint_state_to_angle for every message; ``single_name``: truth's rule (a message
        with one joint name is that joint, whatever its name)."""
        out = self._base()
        angle = np.zeros(len(self.positions))
        for layout in self.layouts:
            sec, nanosec, frame_id, names, arrays = layout.fields
            index = layout.index
            out.sec[index] = layout.sec
            out.nanosec[index] = layout.nanosec
            for i in index.tolist():
                out.frame[i] = frame_id
            name = joint
            if single_name and joint not in names and len(names) == 1:
                name = names[0]
            if name not in names or arrays[0][1] != len(names):
                # every message of the layout gives the same reason: ask the per-message
                # conversion on the first (a rosbags-like message)
                reason = joint_state_to_angle(_JointLike(names, arrays[0][1]), name)
                out.status[index] = BAD
                for i in index.tolist():
                    out.reason[i] = reason
                continue
            offset, count = arrays[0]
            values = layout.float64(offset, count)[:, names.index(name)]
            stamps = layout.sec.astype(np.float64) + layout.nanosec.astype(np.float64) * 1e-9
            out.stamp[index] = stamps
            angle[index] = values
            bad = ~np.isfinite(values)
            if bad.any():
                for i, value in zip(index[bad].tolist(), values[bad].tolist()):
                    out.status[i] = BAD
                    out.reason[i] = f'angle of {name!r} is not finite ({value})'
        for i, msg in self.messages:
            result = joint_state_to_angle(msg, joint)
            if single_name and isinstance(result, str) and len(msg.name) == 1:
                result = joint_state_to_angle(msg, msg.name[0])
            copy_header(out, i, msg)
            if isinstance(result, str):
                out.status[i] = BAD
                out.reason[i] = result
            else:
                out.stamp[i], angle[i] = result
        out.value = angle
        return out

    def first_positions(self) -> tuple[list[int], list[float]]:
        """(stamp ns, position[0]) of the messages with a position, in order (the
        recorded cable_length)."""
        rows: list[tuple[int, int, float]] = []
        for layout in self.layouts:
            offset, count = layout.fields[4][0]
            if not count:
                continue
            ns = (layout.sec * 1_000_000_000 + layout.nanosec).tolist()
            rows += zip(layout.index.tolist(), ns,
                        layout.float64(offset, count)[:, 0].tolist())
        for i, msg in self.messages:
            if len(msg.position):
                rows.append((i, msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                             float(msg.position[0])))
        rows.sort()
        return [ns for _, ns, _ in rows], [v for _, _, v in rows]

    # --- colour readings ------------------------------------------------------------
    def readings(self, sensors: int) -> Converted:
        """image_to_readings for every message: rows as one array when they all have one
        shape, else a list."""
        out = self._base()
        pieces: list[tuple[np.ndarray, np.ndarray]] = []   # (indices, rows)
        singles: list[tuple[int, np.ndarray]] = []
        for layout in self.layouts:
            sec, nanosec, frame_id, height, width, encoding, is_bigendian, step, offset, \
                count = layout.fields
            index = layout.index
            out.sec[index] = layout.sec
            out.nanosec[index] = layout.nanosec
            for i in index.tolist():
                out.frame[i] = frame_id
            # The conversion's checks depend on the layout only: run it on the first message.
            probe = _ImageLike(height, width, step, encoding, np.ascontiguousarray(
                layout.uint8(offset, count)[0]), layout.sec[0], layout.nanosec[0])
            result = image_to_readings(probe, sensors)
            if isinstance(result, str):
                out.status[index] = BAD
                for i in index.tolist():
                    out.reason[i] = result
                continue
            lower = encoding.lower()
            channels = RGB_ENCODINGS.get(lower) or CLASS_ENCODINGS.get(lower)
            data = layout.uint8(offset, count)
            if step == channels:
                rows = data[:, :height * channels].reshape(-1, height, channels)
            else:
                columns = (np.arange(height) * step)[:, None] + np.arange(channels)
                rows = data[:, columns]
            if channels == 1:
                rows = rows[:, :, 0]
            elif lower == 'bgr8':
                rows = rows[:, :, ::-1]
            out.stamp[index] = (layout.sec.astype(np.float64)
                                + layout.nanosec.astype(np.float64) * 1e-9)
            pieces.append((index, np.ascontiguousarray(rows)))
        for i, msg in self.messages:
            result = image_to_readings(msg, sensors)
            copy_header(out, i, msg)
            if isinstance(result, str):
                out.status[i] = BAD
                out.reason[i] = result
            else:
                out.stamp[i] = result[0]
                singles.append((i, result[1]))
        shapes = {rows.shape[1:] for _, rows in pieces} | {r.shape for _, r in singles}
        dtypes = {rows.dtype for _, rows in pieces} | {r.dtype for _, r in singles}
        if len(shapes) <= 1 and len(dtypes) <= 1:
            shape = shapes.pop() if shapes else (sensors, 3)
            value = np.zeros((len(self.positions), *shape), dtype=np.uint8)
            for index, rows in pieces:
                value[index] = rows
            for i, row in singles:
                value[i] = row
        else:
            value = [None] * len(self.positions)
            for index, rows in pieces:
                for i, row in zip(index.tolist(), rows):
                    value[i] = row
            for i, row in singles:
                value[i] = row
        out.value = value
        return out


class _JointLike:
    """What joint_state_to_angle reads, for a layout's reason (names and position count)."""

    class _Stamp:
        sec = 0
        nanosec = 0

    class _Header:
        pass

    def __init__(self, names: list[str], count: int) -> None:
        self.name = names
        self.position = [0.0] * count
        self.header = self._Header()
        self.header.stamp = self._Stamp()


class _ImageLike:
    """What image_to_readings reads, for a layout's checks."""

    class _Header:
        pass

    class _Stamp:
        pass

    def __init__(self, height: int, width: int, step: int, encoding: str, data: np.ndarray,
                 sec: int, nanosec: int) -> None:
        self.height = height
        self.width = width
        self.step = step
        self.encoding = encoding
        self.data = data
        self.header = self._Header()
        self.header.stamp = self._Stamp()
        self.header.stamp.sec = int(sec)
        self.header.stamp.nanosec = int(nanosec)


class _Lengths:
    """cable_length outputs of one batch: message positions, release order, and their CDR
    bytes as (lengths, size) uint8 rows."""

    __slots__ = ('positions', 'number', 'order', 'rows')

    def __init__(self, positions: np.ndarray, number: int, order: np.ndarray,
                 rows: np.ndarray) -> None:
        self.positions = positions
        self.number = number
        self.order = order
        self.rows = rows


class WinchBlocks:
    """Per-winch state of the block replay (held inputs, order, counters)."""

    def __init__(self, replay: Any, w: Any, number: int) -> None:
        self.replay = replay
        self.w = w
        self.number = number                  # position in the replay's winch list
        self.order = BatchOrder(w.setup.max_skew)
        # push number -> (stream, stamp, angle or row, sec, nanosec, frame) of held inputs
        self.carry: dict[int, tuple] = {}
        self.last_stamp: float | None = w.pipeline.last_stamp
        # (records list, message position, events list) of the last vernier_events output
        self.last_events: tuple | None = None


class BlockReplay:
    """Runs a Replay in blocks (see the module doc)."""

    def __init__(self, replay: Any, block: int = BLOCK) -> None:
        self.replay = replay
        self.block = block
        self.states = [WinchBlocks(replay, w, k) for k, w in enumerate(replay.winches)]
        self.topics_of = {}    # topic -> [(state, what)]
        for state in self.states:
            w = state.w
            for topic, what in ((w.joint_topic, 'joint'), (w.colour_topic, 'colour'),
                                (w.truth_topic, 'truth'), (w.recorded_topic, 'recorded')):
                if topic:
                    self.topics_of.setdefault(topic, []).append((state, what))

    def run(self) -> dict:
        replay = self.replay
        winches = replay.winches
        pause = 2 * max(w.setup.max_skew for w in winches) * 1e9 if winches else 0
        last_time = None
        for conns, times, data in replay.bag.raw_columns(list(replay.routes), self.block):
            # The node's flush timer: a pause of more than 2 max_skew releases what is held.
            stamps = np.array(times, dtype=np.int64)
            previous = np.concatenate(([stamps[0] if last_time is None else last_time],
                                       stamps[:-1]))
            cuts = np.flatnonzero(stamps - previous > pause).tolist()
            start = 0
            for cut in cuts:
                if cut > start:
                    self.process(conns[start:cut], times[start:cut], data[start:cut])
                for state in self.states:
                    self.flush(state, times[cut - 1] if cut else last_time)
                start = cut
            if start:
                self.process(conns[start:], times[start:], data[start:])
            else:
                self.process(conns, times, data)
            last_time = times[-1]
        for state in self.states:
            self.flush(state, last_time or 0)
        return replay.report()

    # --- one block ------------------------------------------------------------------
    def process(self, conns: list, times: list[int], data: list[bytes]) -> None:
        if not times:
            return
        # Messages by topic: one pass over the connection ids, then arrays.
        ids = np.fromiter((c.id for c in conns), dtype=np.int64, count=len(conns))
        first = {}
        for cid in np.unique(ids).tolist():
            first[cid] = conns[int(np.argmax(ids == cid))]
        by_topic: dict[str, np.ndarray] = {}
        for cid, conn in first.items():
            where = np.flatnonzero(ids == cid)
            if conn.topic in by_topic:
                where = np.sort(np.concatenate((by_topic[conn.topic], where)))
            by_topic[conn.topic] = where
        topics: dict[str, TopicBlock] = {}
        for topic, where in by_topic.items():
            positions = where.tolist()
            topics[topic] = TopicBlock(self.replay, topic, positions,
                                       [times[k] for k in positions],
                                       [data[k] for k in positions])
        records: list = []   # outputs of every winch, written in the node's order
        for state in self.states:
            self.process_winch(state, topics, times, records)
        self._times = times
        self.write(records)

    def process_winch(self, state: WinchBlocks, topics: dict[str, TopicBlock],
                      times: list[int], records: list) -> None:
        replay = self.replay
        w = state.w
        setup = w.setup
        pipeline = w.pipeline
        joint = topics.get(w.joint_topic)
        colour = topics.get(w.colour_topic)
        # Truth and the recorded lengths: lists only (no output).
        extra_bad: list[tuple[int, str]] = []   # (position, reason) undecodable elsewhere
        if w.truth_topic and w.truth_topic in topics:
            truth = topics[w.truth_topic]
            converted = truth.angles(setup.cable_name, single_name=True)
            good = converted.status == OK
            w.truth_stamps += converted.stamp[good].tolist()
            w.truth += converted.value[good].tolist()
            extra_bad += [(int(converted.positions[i]), converted.reason[i])
                          for i in np.flatnonzero(converted.status == UNDECODABLE).tolist()]
        if w.recorded_topic and w.recorded_topic in topics:
            recorded = topics[w.recorded_topic]
            ns, values = recorded.first_positions()
            w.recorded += list(zip(ns, values))
            extra_bad += [(int(recorded.positions[i]), recorded.undecodable_reason(i, name))
                          for i, name in recorded.undecodable]
        parts = []
        if joint is not None:
            parts.append((ENCODER, joint.angles(setup.drum_joint)))
        if colour is not None:
            parts.append((COLOURS, colour.readings(setup.config.mast.sensors)))
        if not parts:
            self.bad_only(state, extra_bad)
            return
        # This winch's joint and colour messages in storage order.
        streams = np.concatenate([np.full(len(c.positions), s, np.int8) for s, c in parts])
        positions = np.concatenate([c.positions for _, c in parts])
        local = np.concatenate([np.arange(len(c.positions)) for _, c in parts])
        status = np.concatenate([c.status for _, c in parts])
        stamps = np.concatenate([c.stamp for _, c in parts])
        order = np.argsort(positions, kind='stable')
        streams, positions, local, status, stamps = (
            streams[order], positions[order], local[order], status[order], stamps[order])
        conv = {s: c for s, c in parts}
        pushed = np.flatnonzero(status == OK)
        push_streams = streams[pushed]
        push_stamps = stamps[pushed]
        base = state.order.pushes
        taken, counts, released = state.order.push_many(push_streams, push_stamps)
        # Counters and the last bad input's reason, as the per-message pipeline keeps them.
        decodable = status != UNDECODABLE
        c = pipeline.counters
        c['joint_states'] += int(np.count_nonzero(decodable & (streams == ENCODER)))
        c['color_readings'] += int(np.count_nonzero(decodable & (streams == COLOURS)))
        c['bad_joint_states'] += int(np.count_nonzero((status == BAD) & (streams == ENCODER)))
        c['bad_color_readings'] += int(np.count_nonzero((status == BAD)
                                                        & (streams == COLOURS)))
        c['stamp_backwards'] += int(np.count_nonzero(taken == BatchOrder.BACKWARDS))
        c['stamp_late'] += int(np.count_nonzero(taken == BatchOrder.LATE))
        undecodable_here = int(np.count_nonzero(status == UNDECODABLE))
        reasons = self.reasons(streams, positions, local, status, stamps, pushed, taken, conv)
        reasons += extra_bad
        reasons.sort(key=lambda r: r[0])
        # Inputs released, for the estimator.
        kinds, feed_stamps, refs, angles, rows, enc_info = self.released_inputs(
            state, released, base, pushed, streams, local, conv)
        # Messages that call output() (decodable joint/colour messages) and how many inputs
        # had been released at each.
        calls = np.flatnonzero(decodable)
        released_at = np.zeros(len(positions), dtype=np.int64)
        if pushed.size:
            released_at[pushed] = counts
            # a message not pushed (bad) sees the releases of the pushes before it
            released_at = np.maximum.accumulate(released_at)
        call_released = released_at[calls]
        call_positions = positions[calls]
        # pipeline.last_stamp after each call: stamp of the newest encoder input released
        is_encoder = kinds == ENCODER
        last_encoder = np.where(is_encoder, np.arange(len(kinds)), -1)
        last_encoder = np.maximum.accumulate(last_encoder) if len(kinds) else last_encoder
        est = pipeline.estimator
        done = 0
        for k, stamp in self.diagnostic_calls(state, call_released, last_encoder,
                                              feed_stamps):
            upto = int(call_released[k])
            if upto > done:
                self.feed(state, est, kinds, feed_stamps, refs, angles, rows, enc_info,
                          done, upto, call_released, call_positions, times, records)
                done = upto
            # counters as they were at that message
            position = int(call_positions[k])
            snapshot = self.counters_at(state, position, positions, streams, status, taken,
                                        pushed, reasons, extra_bad)
            saved = (dict(pipeline.counters), pipeline.last_reason, w.undecodable)
            pipeline.counters.update(snapshot[0])
            pipeline.last_reason = snapshot[1]
            w.undecodable = snapshot[2]
            records.append((position, state.number, 2, len(records), '/diagnostics',
                            times[position], replay.diagnostics_message(w, stamp)))
            pipeline.counters.update(saved[0])
            pipeline.last_reason, w.undecodable = saved[1], saved[2]
        if len(kinds) > done:
            self.feed(state, est, kinds, feed_stamps, refs, angles, rows, enc_info, done,
                      len(kinds), call_released, call_positions, times, records)
        w.undecodable += undecodable_here + len(extra_bad)
        if reasons:
            pipeline.last_reason = reasons[-1][1]
        if is_encoder.any():
            j = int(last_encoder[-1])
            pipeline.last_stamp = float(feed_stamps[j])
            pipeline.last_angle = float(angles[refs[j]])
        # Held inputs: keep their data for the next block.
        held = state.order.holding()
        carry = {}
        for number in held:
            if number >= base:
                p = int(pushed[number - base])
                stream = int(streams[p])
                cv = conv[stream]
                i = int(local[p])
                carry[number] = (stream, float(cv.stamp[i]), cv.value[i], int(cv.sec[i]),
                                 int(cv.nanosec[i]), cv.frame[i])
            else:
                carry[number] = state.carry[number]
        state.carry = carry

    def bad_only(self, state: WinchBlocks, extra_bad: list[tuple[int, str]]) -> None:
        if extra_bad:
            state.w.undecodable += len(extra_bad)
            state.w.pipeline.last_reason = max(extra_bad, key=lambda r: r[0])[1]

    def reasons(self, streams, positions, local, status, stamps, pushed, taken, conv
                ) -> list[tuple[int, str]]:
        """(position, reason) of every bad input of the block, in storage order."""
        out: list[tuple[int, str]] = []
        for p in np.flatnonzero(status != OK).tolist():
            out.append((int(positions[p]), conv[int(streams[p])].reason[int(local[p])]))
        for j in np.flatnonzero(taken != BatchOrder.TAKEN).tolist():
            p = int(pushed[j])
            topic = 'joint_states' if streams[p] == ENCODER else 'color_readings'
            stamp = float(stamps[p])
            if taken[j] == BatchOrder.BACKWARDS:
                reason = f'{topic} stamp {stamp:.6f} s goes backwards'
            else:
                reason = (f'{topic} stamp {stamp:.6f} s arrived after newer inputs of the '
                          'other stream were processed')
            out.append((int(positions[p]), reason))
        return out

    def counters_at(self, state, position, positions, streams, status, taken, pushed,
                    reasons, extra_bad) -> tuple[dict, str, int]:
        """Pipeline counters, last reason and undecodable count after the message at
        ``position`` (for a diagnostic written there)."""
        w = state.w
        c = dict(w.pipeline.counters)
        # the block's totals were added already: take back what comes after ``position``
        after = positions > position
        decodable = status != UNDECODABLE
        c['joint_states'] -= int(np.count_nonzero(after & decodable & (streams == ENCODER)))
        c['color_readings'] -= int(np.count_nonzero(after & decodable & (streams == COLOURS)))
        c['bad_joint_states'] -= int(np.count_nonzero(after & (status == BAD)
                                                      & (streams == ENCODER)))
        c['bad_color_readings'] -= int(np.count_nonzero(after & (status == BAD)
                                                        & (streams == COLOURS)))
        later = positions[pushed] > position
        c['stamp_backwards'] -= int(np.count_nonzero(later & (taken == BatchOrder.BACKWARDS)))
        c['stamp_late'] -= int(np.count_nonzero(later & (taken == BatchOrder.LATE)))
        undecodable = w.undecodable + int(np.count_nonzero(~after & ~decodable)) + sum(
            1 for pos, _ in extra_bad if pos <= position)
        reason = w.pipeline.last_reason
        for pos, text in reasons:
            if pos > position:
                break
            reason = text
        return c, reason, undecodable

    def released_inputs(self, state, released, base, pushed, streams, local, conv):
        """Arrays for LengthEstimator.feed from the released push numbers (inputs held from
        an earlier block first in the value arrays)."""
        n = len(released)
        kinds = np.zeros(n, dtype=np.int8)
        stamps = np.zeros(n)
        refs = np.zeros(n, dtype=np.int64)
        numbers = np.asarray(released, dtype=np.int64)
        new = numbers >= base
        old = np.flatnonzero(~new).tolist()
        old_angles, old_rows, old_info = [], [], []
        for j in old:
            stream, stamp, value, sec, nanosec, frame = state.carry[int(numbers[j])]
            kinds[j] = stream
            stamps[j] = stamp
            if stream == ENCODER:
                refs[j] = len(old_angles)
                old_angles.append(value)
                old_info.append((sec, nanosec, frame))
            else:
                refs[j] = len(old_rows)
                old_rows.append(value)
        joint = conv.get(ENCODER)
        colour = conv.get(COLOURS)
        n_joint = len(joint.positions) if joint is not None else 0
        angles = np.concatenate([np.asarray(old_angles, dtype=np.float64),
                                 joint.value if joint is not None else np.zeros(0)])
        if colour is None:
            rows: Any = np.asarray(old_rows) if old_rows else np.zeros((0, 1), np.uint8)
        elif isinstance(colour.value, np.ndarray) and all(
                isinstance(r, np.ndarray) and r.shape == colour.value.shape[1:]
                and r.dtype == colour.value.dtype for r in old_rows):
            rows = (np.concatenate([np.asarray(old_rows, dtype=colour.value.dtype)
                                    .reshape(-1, *colour.value.shape[1:]), colour.value])
                    if old_rows else colour.value)
        else:
            rows = list(old_rows) + list(colour.value)
        if new.any():
            p = pushed[numbers[new] - base]
            s = streams[p]
            kinds[new] = s
            loc = local[p]
            is_enc = s == ENCODER
            where = np.flatnonzero(new)
            enc_where = where[is_enc]
            col_where = where[~is_enc]
            if enc_where.size:
                stamps[enc_where] = joint.stamp[loc[is_enc]]
                refs[enc_where] = len(old_angles) + loc[is_enc]
            if col_where.size:
                stamps[col_where] = colour.stamp[loc[~is_enc]]
                refs[col_where] = len(old_rows) + loc[~is_enc]
        info = (old_info, joint, len(old_angles), n_joint)
        return kinds, stamps, refs, angles, rows, info

    def diagnostic_calls(self, state, call_released, last_encoder, feed_stamps
                         ) -> list[tuple[int, float]]:
        """(index, pipeline.last_stamp) of the output() calls that write /diagnostics; sets
        first_stamp and next_diagnostics as output() does."""
        w = state.w
        replay = self.replay
        period = replay.diagnostics_period
        n = len(call_released)
        if n == 0:
            return []
        # pipeline.last_stamp after each call (-inf while None)
        ls = np.full(n, -math.inf)
        have = call_released > 0
        if have.any():
            idx = last_encoder[call_released[have] - 1]
            values = np.where(idx >= 0, feed_stamps[np.maximum(idx, 0)], -math.inf)
            ls[have] = values
        if state.last_stamp is not None:
            ls = np.maximum(ls, state.last_stamp)
        ls = np.maximum.accumulate(ls)
        if w.first_stamp is None:
            found = np.flatnonzero(ls > -math.inf)
            if not found.size:
                return []
            k = int(found[0])
            w.first_stamp = float(ls[k])
            w.next_diagnostics = w.first_stamp + period
        state.last_stamp = float(ls[-1]) if ls[-1] > -math.inf else state.last_stamp
        fires = []
        if replay.writer is None:
            return fires
        start = 0
        while True:
            k = int(np.searchsorted(ls[start:], w.next_diagnostics, side='left')) + start
            if k >= n:
                break
            stamp = float(ls[k])
            w.next_diagnostics += period * (math.floor(
                (stamp - w.next_diagnostics) / period) + 1)
            fires.append((k, stamp))
            start = k + 1
        return fires

    def feed(self, state, est, kinds, stamps, refs, angles, rows, enc_info, a, b,
             call_released, call_positions, times, records) -> None:
        """The estimator over released inputs [a, b); lengths and events to the winch and
        (with a writer) to ``records``, each at the message that released its input."""
        w = state.w
        result = est.feed(kinds[a:b], stamps[a:b], refs[a:b], angles, rows)
        if result.index.size:
            index = result.index + a
            w.stamps += result.stamp.tolist()
            w.lengths += result.length.tolist()
            enc_refs = refs[index]
            old_info, joint, n_old, _ = enc_info
            sec = np.zeros(index.size, dtype=np.int64)
            nanosec = np.zeros(index.size, dtype=np.int64)
            is_new = enc_refs >= n_old
            if is_new.any():
                loc = enc_refs[is_new] - n_old
                sec[is_new] = joint.sec[loc]
                nanosec[is_new] = joint.nanosec[loc]
            for j in np.flatnonzero(~is_new).tolist():
                sec[j], nanosec[j], _ = old_info[int(enc_refs[j])]
            w.length_ns += (sec * 1_000_000_000 + nanosec).tolist()
            if self.replay.writer is not None:
                frames = [joint.frame[ref - n_old] if ref >= n_old else old_info[ref][2]
                          for ref in enc_refs.tolist()]
                calls = np.searchsorted(call_released, index, side='right')
                positions = call_positions[calls]
                self.length_records(state, positions, index, sec, nanosec, frames, result,
                                    times, records)
        for j, events in result.events:
            w.events += len(events)
            if self.replay.writer is not None:
                k = int(np.searchsorted(call_released, j + a, side='right'))
                position = int(call_positions[k])
                last = state.last_events
                if last is not None and last[0] is records and last[1] == position:
                    # the node sends the events one message released in one message
                    last[2].extend(events)
                    continue
                events = list(events)
                records.append((position, state.number, 1, len(records),
                                'vernier_events', times[position], events))
                state.last_events = (records, position, events)

    def length_records(self, state, positions, order, sec, nanosec, frames, result, times,
                       records) -> None:
        """cable_length bytes of a batch of lengths (rosbags' bytes, built as arrays)."""
        w = state.w
        name = w.setup.cable_name
        lengths = result.length
        velocities = result.velocity
        by_frame: dict[str, list[int]] = {}
        for j, frame in enumerate(frames):
            by_frame.setdefault(frame, []).append(j)
        for frame, members in by_frame.items():
            idx = np.asarray(members, dtype=np.int64)
            data = None
            try:
                template = encode_joint_state(0, 0, frame, [name], (0.0,), (0.0,), ())
                parsed = parse_joint_state(template)
                if (parsed is None or int(sec[idx].min()) < -2 ** 31
                        or int(sec[idx].max()) >= 2 ** 31):
                    raise ValueError('not a plain layout')
                (pos_off, _), (vel_off, _), _ = parsed[4]
                buf = np.tile(np.frombuffer(template, dtype=np.uint8), (idx.size, 1))
                buf[:, 4:8] = sec[idx].astype('<i4').view(np.uint8).reshape(-1, 4)
                buf[:, 8:12] = nanosec[idx].astype('<u4').view(np.uint8).reshape(-1, 4)
                buf[:, pos_off:pos_off + 8] = lengths[idx].astype('<f8').view(
                    np.uint8).reshape(-1, 8)
                buf[:, vel_off:vel_off + 8] = velocities[idx].astype('<f8').view(
                    np.uint8).reshape(-1, 8)
                data = buf
            except Exception:  # anything odd: one by one, as write_length does
                data = None
            if data is not None:
                # one bulk record: positions, release order and CDR rows of these lengths
                records.append(_Lengths(positions[idx], state.number, order[idx], data))
                continue
            for j in members:
                position = int(positions[j])
                records.append((position, state.number, 0, int(order[j]), 'cable_length',
                                times[position], (int(sec[j]), int(nanosec[j]), frame,
                                                  float(lengths[j]), float(velocities[j]))))

    def write(self, records: list) -> None:
        """Outputs in the per-message order: by message, winch, then lengths (in release
        order), events, diagnostics; runs of cable_length bytes written in bulk."""
        replay = self.replay
        writer = replay.writer
        if writer is None or not records:
            return
        from cable_vernier.bag.replay import topic_in
        winches = replay.winches
        # Key columns of every output; bulk length rows are named by (source, row).
        pos, num, kind, seq, src, row, tid = [], [], [], [], [], [], []
        names: list[str] = []
        name_id: dict[str, int] = {}
        singles: list = []
        bulk_rows: list[np.ndarray] = []

        def topic_id(name: str) -> int:
            if name not in name_id:
                name_id[name] = len(names)
                names.append(name)
            return name_id[name]
        for r in records:
            if isinstance(r, _Lengths):
                m = r.rows.shape[0]
                pos.append(r.positions)
                num.append(np.full(m, r.number))
                kind.append(np.zeros(m, dtype=np.int64))
                seq.append(np.asarray(r.order, dtype=np.int64))
                src.append(np.full(m, len(bulk_rows)))
                row.append(np.arange(m))
                tid.append(np.full(m, topic_id(topic_in(winches[r.number].namespace,
                                                        'cable_length'))))
                bulk_rows.append(r.rows)
            else:
                position, number, k, order, name, _, data = r
                pos.append(np.array([position]))
                num.append(np.array([number]))
                kind.append(np.array([k]))
                seq.append(np.array([order]))
                src.append(np.array([-1]))
                row.append(np.array([len(singles)]))
                if name != '/diagnostics':
                    name = topic_in(winches[number].namespace, name)
                tid.append(np.array([topic_id(name)]))
                singles.append(data)
        pos = np.concatenate(pos)
        num = np.concatenate(num)
        kind = np.concatenate(kind)
        order = np.lexsort((np.concatenate(seq), kind, num, pos))
        pos = pos[order]
        num = num[order]
        kind = kind[order]
        src = np.concatenate(src)[order]
        row = np.concatenate(row)[order]
        tid = np.concatenate(tid)[order]
        bulk = src >= 0
        stamps = np.asarray(self._times, dtype=np.int64)[pos]
        # Runs of bulk cable_length records on one topic (and one row source), in order.
        change = np.flatnonzero((src[1:] != src[:-1]) | (tid[1:] != tid[:-1])
                                | ~bulk[1:] | ~bulk[:-1]) + 1
        bounds = [0, *change.tolist(), len(order)]
        for a, b in zip(bounds, bounds[1:]):
            name = names[int(tid[a])]
            if bulk[a]:
                writer.write_raw_many(name, stamps[a:b], bulk_rows[int(src[a])][row[a:b]])
                continue
            j = int(row[a])
            data = singles[j]
            timestamp = int(stamps[a])
            w = winches[int(num[a])]
            if kind[a] == 0:
                replay.write_length(w, timestamp, *data)
            elif kind[a] == 1:
                writer.write(name, timestamp, replay.events_message(data))
            else:
                writer.write(name, timestamp, data)

    # --- pauses and the end ---------------------------------------------------------
    def flush(self, state: WinchBlocks, timestamp: int) -> None:
        """The node's flush: everything held is processed; outputs at ``timestamp``."""
        replay = self.replay
        w = state.w
        released = state.order.flush()
        out_lengths = []
        out_events = []
        if released:
            for number in released:
                stream, stamp, value, sec, nanosec, frame = state.carry.pop(number)
                est = w.pipeline.estimator
                if stream == ENCODER:
                    sample = est.on_encoder(stamp, value)
                    w.pipeline.last_angle = float(value)
                    w.pipeline.last_stamp = stamp
                    state.last_stamp = stamp
                    if sample is not None:
                        out_lengths.append((sample, sec, nanosec, frame))
                else:
                    est.on_colours(stamp, value)
                out_events += est.pop_events()
        pipeline = w.pipeline
        stamp = pipeline.last_stamp
        if w.first_stamp is None and stamp is not None:
            w.first_stamp = stamp
            w.next_diagnostics = stamp + replay.diagnostics_period
        writer = replay.writer
        for sample, sec, nanosec, frame in out_lengths:
            w.stamps.append(sample.stamp)
            w.lengths.append(sample.length)
            w.length_ns.append(sec * 1_000_000_000 + nanosec)
            if writer is not None:
                replay.write_length(w, timestamp, sec, nanosec, frame, sample.length,
                                    sample.velocity)
        if out_events:
            w.events += len(out_events)
            if writer is not None:
                replay.write_events(w, timestamp, out_events)
        if w.next_diagnostics is not None and stamp is not None and \
                stamp >= w.next_diagnostics:
            w.next_diagnostics += replay.diagnostics_period * (math.floor(
                (stamp - w.next_diagnostics) / replay.diagnostics_period) + 1)
            if writer is not None:
                replay.write_diagnostics(w, timestamp, stamp)
