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
