"""One deterministic order for the two input streams of a winch (encoder, colour readings).

The estimator's output depends on how encoder samples and colour readings interleave. Live,
they arrive on two topics whose relative arrival order is up to the middleware; in a bag, it
is up to the recorder. To make the live node and offline replay feed the estimator exactly
the same sequence, both push their inputs through a :class:`StampOrder`, which releases them
sorted by (message stamp, stream: encoder first, arrival within the stream) — a function of
the two per-stream sequences alone, whatever their interleaving, as long as neither stream
lags the other by more than ``max_skew`` seconds of stamp time.

Release rule: an input of stamp t is released once every other stream has shown an input
that sorts after it (so none can still come before it). A stream that falls more than
``max_skew`` behind no longer holds the other back: inputs up to (newest stamp - max_skew)
are released, and a later input older than what was released is rejected as late (counted).
Within a stream, a stamp older than the previous one is rejected as going backwards.
"""
from __future__ import annotations

from collections import deque
import math
from typing import Any, NamedTuple

import numpy as np


ENCODER = 0
COLOURS = 1
STREAMS = (ENCODER, COLOURS)
STREAM_NAMES = {ENCODER: 'joint_states', COLOURS: 'color_readings'}


class Input(NamedTuple):
    """One input of the estimator: ``value`` is the angle (encoder) or the readings. Sorted as
    a tuple: (stamp, stream, seq) is unique, so ``value`` is never compared."""

    stamp: float
    stream: int
    seq: int
    value: Any
    extra: Any = None   # passed through (e.g. the message's frame_id)


_new_input = tuple.__new__


class StampOrder:
    """Merges the encoder and colour streams of one winch into stamp order.

    Held inputs are kept as two queues, one per stream: within a stream, accepted stamps never
    decrease, so each queue is already in (stamp, push) order and the release order is their
    merge (an encoder input first at equal stamps)."""

    def __init__(self, max_skew: float = 0.1) -> None:
        if not max_skew > 0:
            raise ValueError(f'max_skew must be positive: {max_skew}')
        self.max_skew = float(max_skew)
        self.reset()

    def reset(self) -> None:
        self.held: tuple[deque[Input], deque[Input]] = (deque(), deque())
        self.last = [-math.inf, -math.inf]       # newest stamp per stream
        self.released: tuple[float, int] = (-math.inf, -1)
        self.seq = 0
        self.counters = {'backwards': 0, 'late': 0}

    def push(self, stream: int, stamp: float, value: Any, extra: Any = None
             ) -> tuple[list[Input], str | None]:
        """Add one input; returns the inputs now released (in order) and, when this input is
        rejected, the reason ('backwards' within its stream, or 'late')."""
        if stream != ENCODER and stream != COLOURS:
            raise ValueError(f'unknown stream {stream}')
        last = self.last
        if stamp < last[stream]:
            self.counters['backwards'] += 1
            return [], 'backwards'
        released_stamp, released_stream = self.released
        # (stamp, stream) < self.released, without building tuples (this runs per message)
        if stamp < released_stamp or (stamp == released_stamp and stream < released_stream):
            self.counters['late'] += 1
            return [], 'late'
        last[stream] = stamp
        seq = self.seq
        self.seq = seq + 1
        encoders, colours = self.held
        # tuple.__new__: the named tuple without its Python-level __new__ (per message)
        (colours if stream else encoders).append(
            _new_input(Input, (stamp, stream, seq, value, extra)))
        # Release what no input still to come can precede (see the module docstring): an
        # input at or below the horizon, or one that sorts before the other stream's newest,
        # i.e. (s, ENCODER) < (last colour, COLOURS) <=> s <= last colour, and
        # (s, COLOURS) < (last encoder, ENCODER) <=> s < last encoder.
        last_encoder, last_colour = last
        # max(last), the same pick with NaN
        horizon = (last_colour if last_colour > last_encoder else last_encoder) - self.max_skew
        out: list[Input] = []
        while True:
            if encoders:
                first = encoders[0]
                if not colours or first[0] <= colours[0][0]:
                    item_stamp = first[0]
                    if not (item_stamp <= horizon or item_stamp <= last_colour):
                        break
                    out.append(encoders.popleft())
                    continue
            if colours:
                item_stamp = colours[0][0]
                if not (item_stamp <= horizon or item_stamp < last_encoder):
                    break
                out.append(colours.popleft())
            else:
                break
        if out:
            last_out = out[-1]
            key = (last_out[0], last_out[1])
            if key > self.released:
                self.released = key
        return out, None

    def _pop(self) -> Input:
        """The first held input in release order (there is one)."""
        encoders, colours = self.held
        if encoders and (not colours or encoders[0].stamp <= colours[0].stamp):
            return encoders.popleft()
        return colours.popleft()

    def flush(self) -> list[Input]:
        """Release everything held (end of a bag, or a stream that went silent)."""
        out = [self._pop() for _ in range(self.pending)]
        if out:
            self.released = max(self.released, (out[-1].stamp, out[-1].stream))
        return out

    def flush_older(self, stamp: float) -> list[Input]:
        """Release what is older than ``stamp`` (a node's timer when one stream stopped)."""
        out = []
        encoders, colours = self.held
        while encoders or colours:
            first = min(q[0].stamp for q in self.held if q)
            if not first < stamp:
                break
            item = self._pop()
            self.released = max(self.released, (item.stamp, item.stream))
            out.append(item)
        return out

    @property
    def pending(self) -> int:
        return len(self.held[0]) + len(self.held[1])


class BatchOrder:
    """:class:`StampOrder` for many inputs at once (offline replay): the same rule, the same
    releases and rejections, on plain numbers instead of :class:`Input` tuples.

    Inputs are named by their push number (0, 1, ... over the object's life, rejected ones
    included): ``push_many`` returns, per push, 0 (taken), 1 (backwards) or 2 (late) and how
    many inputs had been released after it, and the push numbers in release order. Held
    inputs stay between calls (each stream's held inputs are in push order, so the heap is
    a merge of two queues).
    """

    TAKEN, BACKWARDS, LATE = 0, 1, 2

    def __init__(self, max_skew: float = 0.1) -> None:
        if not max_skew > 0:
            raise ValueError(f'max_skew must be positive: {max_skew}')
        self.max_skew = float(max_skew)
        self.last = [-math.inf, -math.inf]
        self.released: tuple[float, int] = (-math.inf, -1)
        self.pushes = 0
        self.held: tuple[list[tuple[float, int]], list[tuple[float, int]]] = ([], [])
        self.fast_batches = 0     # push_many calls done with arrays (for tests)

    def push_many(self, streams: Any, stamps: Any
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Push every input in turn (finite stamps: the replay's conversions refuse others).
        Returns int64 arrays: status per push, inputs released after each push, push numbers
        released in order."""
        streams = np.asarray(streams, dtype=np.int64).reshape(-1)
        stamps = np.asarray(stamps, dtype=np.float64).reshape(-1)
        fast = self._push_arrays(streams, stamps)
        if fast is not None:
            self.fast_batches += 1
            return fast
        status, counts, out = self._push_loop(streams.tolist(), stamps.tolist())
        return (np.asarray(status, dtype=np.int64), np.asarray(counts, dtype=np.int64),
                np.asarray(out, dtype=np.int64))

    def _push_arrays(self, kinds: np.ndarray, times: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """push_many with arrays when nothing is rejected (checked), else None.

        Without rejections the inputs released after a push are exactly those that sort
        before the other stream's newest input or lie at or below the horizon (a set closed
        downwards in the release order), so each push's release count is two binary
        searches in the per-stream stamps.
        """
        n = len(kinds)
        if n == 0:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, empty
        is_e = kinds == ENCODER
        is_c = kinds == COLOURS
        if not (is_e | is_c).all() or not np.isfinite(times).all():
            return None
        held_e, held_c = self.held
        old_e = np.array([t for t, _ in held_e], dtype=np.float64)
        old_c = np.array([t for t, _ in held_c], dtype=np.float64)
        last_encoder, last_colour = self.last
        new_e = times[is_e]
        new_c = times[is_c]
        # Nothing goes backwards within a stream.
        for new, last in ((new_e, last_encoder), (new_c, last_colour)):
            if new.size and (new[0] < last or (np.diff(new) < 0).any()):
                return None
        all_e = np.concatenate((old_e, new_e))
        all_c = np.concatenate((old_c, new_c))
        # Newest stamp per stream after each push (stamps only grow within a stream).
        count_e = np.cumsum(is_e)
        count_c = np.cumsum(is_c)
        with np.errstate(invalid='ignore'):
            le = np.where(count_e > 0, new_e[np.maximum(count_e - 1, 0)] if new_e.size
                          else last_encoder, last_encoder)
            lc = np.where(count_c > 0, new_c[np.maximum(count_c - 1, 0)] if new_c.size
                          else last_colour, last_colour)
            horizon = np.maximum(le, lc) - self.max_skew
        pushed_e = old_e.size + count_e
        pushed_c = old_c.size + count_c
        released_e = np.minimum(pushed_e, np.searchsorted(all_e, np.maximum(horizon, lc),
                                                          side='right'))
        released_c = np.minimum(pushed_c, np.maximum(
            np.searchsorted(all_c, horizon, side='right'),
            np.searchsorted(all_c, le, side='left')))
        released = released_e + released_c
        # The release order: held and new inputs by (stamp, stream, push number).
        base = self.pushes
        numbers_e = np.concatenate((np.array([m for _, m in held_e], dtype=np.int64),
                                    base + np.flatnonzero(is_e)))
        numbers_c = np.concatenate((np.array([m for _, m in held_c], dtype=np.int64),
                                    base + np.flatnonzero(is_c)))
        # Each stream is in (stamp, push number) order already: merge the two (an encoder
        # input goes first at equal stamps).
        slot_e = np.arange(all_e.size) + np.searchsorted(all_c, all_e, side='left')
        slot_c = np.arange(all_c.size) + np.searchsorted(all_e, all_c, side='right')
        size = all_e.size + all_c.size
        merged_t = np.empty(size)
        merged_s = np.empty(size, dtype=np.int8)
        merged_n = np.empty(size, dtype=np.int64)
        merged_t[slot_e] = all_e
        merged_t[slot_c] = all_c
        merged_s[slot_e] = ENCODER
        merged_s[slot_c] = COLOURS
        merged_n[slot_e] = numbers_e
        merged_n[slot_c] = numbers_c
        # Releases are prefixes of that order only if no push is late: a push is late when
        # it sorts before the newest input released before it.
        before = np.concatenate(([0], released[:-1]))
        key_t = np.where(before > 0, merged_t[np.maximum(before - 1, 0)], self.released[0])
        key_s = np.where(before > 0, merged_s[np.maximum(before - 1, 0)], self.released[1])
        before_t, before_s = self.released
        if ((times < key_t) | ((times == key_t) & (kinds < key_s)) | (times < before_t)
                | ((times == before_t) & (kinds < before_s))).any():
            return None
        # And each release count must be a prefix of the order (the same inputs).
        total = int(released[-1])
        if (np.diff(released) < 0).any():
            return None
        if total:
            # every push's releases: as many encoder inputs as counted, in the prefix
            prefix_e = np.cumsum(merged_s == ENCODER)
            some = released > 0
            if (prefix_e[released[some] - 1] != released_e[some]).any():
                return None
            self.released = max(self.released, (float(merged_t[total - 1]),
                                                int(merged_s[total - 1])))
        self.last = [float(all_e[-1]) if all_e.size else last_encoder,
                     float(all_c[-1]) if all_c.size else last_colour]
        keep = merged_n[total:].tolist()
        keep_t = merged_t[total:].tolist()
        keep_s = merged_s[total:].tolist()
        held_e[:] = [(t, m) for t, m, k in zip(keep_t, keep, keep_s) if k == ENCODER]
        held_c[:] = [(t, m) for t, m, k in zip(keep_t, keep, keep_s) if k == COLOURS]
        self.pushes = base + n
        return np.zeros(n, dtype=np.int64), released.astype(np.int64), merged_n[:total]

    def _push_loop(self, streams: list[int], stamps: list[float]
                   ) -> tuple[list[int], list[int], list[int]]:
        status: list[int] = []
        counts: list[int] = []
        out: list[int] = []
        last_encoder, last_colour = self.last
        released_stamp, released_stream = self.released
        held_e, held_c = self.held
        # Queues as lists with a read position (the heads are what the heap's top sees).
        ie = ic = 0
        number = self.pushes
        skew = self.max_skew
        add_status = status.append
        add_count = counts.append
        add_out = out.append
        for stream, stamp in zip(streams, stamps):
            if stream == ENCODER:
                if stamp < last_encoder:
                    add_status(1)
                    add_count(len(out))
                    number += 1
                    continue
            elif stream == COLOURS:
                if stamp < last_colour:
                    add_status(1)
                    add_count(len(out))
                    number += 1
                    continue
            else:
                raise ValueError(f'unknown stream {stream}')
            if stamp < released_stamp or (stamp == released_stamp
                                          and stream < released_stream):
                add_status(2)
                add_count(len(out))
                number += 1
                continue
            if stream == ENCODER:
                last_encoder = stamp
                held_e.append((stamp, number))
            else:
                last_colour = stamp
                held_c.append((stamp, number))
            number += 1
            add_status(0)
            horizon = (last_colour if last_colour > last_encoder else last_encoder) - skew
            ne = len(held_e)
            nc = len(held_c)
            while True:
                # The heap's top: the smaller (stamp, stream, push) of the two heads.
                if ie < ne:
                    te, pe = held_e[ie]
                    if ic < nc:
                        tc, pc = held_c[ic]
                        take_encoder = te <= tc
                    else:
                        take_encoder = True
                elif ic < nc:
                    tc, pc = held_c[ic]
                    take_encoder = False
                else:
                    break
                if take_encoder:
                    if not te <= horizon and not te <= last_colour:
                        break
                    add_out(pe)
                    ie += 1
                    if te > released_stamp or (te == released_stamp and released_stream < 0):
                        released_stamp, released_stream = te, ENCODER
                else:
                    if not tc <= horizon and not tc < last_encoder:
                        break
                    add_out(pc)
                    ic += 1
                    if tc > released_stamp or (tc == released_stamp and released_stream < 1):
                        released_stamp, released_stream = tc, COLOURS
            add_count(len(out))
            if ie > 256:
                del held_e[:ie]
                ie = 0
            if ic > 256:
                del held_c[:ic]
                ic = 0
        del held_e[:ie]
        del held_c[:ic]
        self.pushes = number
        self.last = [last_encoder, last_colour]
        self.released = (released_stamp, released_stream)
        return status, counts, out

    def flush(self) -> list[int]:
        """Release everything held, in order."""
        held_e, held_c = self.held
        merged = sorted([(t, ENCODER, n) for t, n in held_e]
                        + [(t, COLOURS, n) for t, n in held_c])
        held_e.clear()
        held_c.clear()
        if merged:
            self.released = max(self.released, merged[-1][:2])
        return [n for _, _, n in merged]

    def holding(self) -> list[int]:
        """Push numbers of the inputs held back."""
        return [n for _, n in self.held[0]] + [n for _, n in self.held[1]]
