"""StampOrder (two queues, written for speed) releases and rejects exactly what its first,
plain version (one heap, the rule written as tuple comparisons, kept here as the reference)
did, on arbitrary arrivals: ties, skew beyond max_skew, late and backwards inputs,
infinities. Not NaN: the first version's tuple comparisons treated one NaN object as equal to
itself (identity), the new one does not; NaN stamps never reach the order (the conversions
reject non-finite stamps as bad input before the pipeline pushes them)."""
import heapq
import math

from hypothesis import given, settings, strategies as st

from cable_vernier.core.input_order import COLOURS, ENCODER, Input, StampOrder


class ReferenceOrder:
    """The first implementation, kept verbatim as the reference (a specification, not a
    second path of the package)."""

    def __init__(self, max_skew):
        self.max_skew = float(max_skew)
        self.heap = []
        self.last = [-math.inf, -math.inf]
        self.released = (-math.inf, -1)
        self.seq = 0
        self.counters = {'backwards': 0, 'late': 0}

    @property
    def pending(self):
        return len(self.heap)

    def flush(self):
        out = [heapq.heappop(self.heap) for _ in range(len(self.heap))]
        if out:
            self.released = max(self.released, (out[-1].stamp, out[-1].stream))
        return out

    def flush_older(self, stamp):
        out = []
        while self.heap and self.heap[0].stamp < stamp:
            item = heapq.heappop(self.heap)
            self.released = max(self.released, (item.stamp, item.stream))
            out.append(item)
        return out

    def push(self, stream, stamp, value, extra=None):
        if stream != ENCODER and stream != COLOURS:
            raise ValueError(f'unknown stream {stream}')
        last = self.last
        if stamp < last[stream]:
            self.counters['backwards'] += 1
            return [], 'backwards'
        if (stamp, stream) < self.released:
            self.counters['late'] += 1
            return [], 'late'
        last[stream] = stamp
        heap = self.heap
        heapq.heappush(heap, Input(stamp, stream, self.seq, value, extra))
        self.seq += 1
        out = []
        horizon = max(last) - self.max_skew
        while heap:
            item = heap[0]
            other = 1 - item.stream
            if not (item.stamp <= horizon or (item.stamp, item.stream) < (last[other], other)):
                break
            heapq.heappop(heap)
            out.append(item)
        if out:
            last_out = out[-1]
            key = (last_out.stamp, last_out.stream)
            if key > self.released:
                self.released = key
        return out, None


stamps = st.one_of(st.integers(0, 60).map(lambda t: t / 1000),
                   st.sampled_from([math.inf, -math.inf, 0.0, -0.0]))
actions = st.lists(st.one_of(
    st.tuples(st.sampled_from(['push']), st.sampled_from([ENCODER, COLOURS]), stamps),
    st.tuples(st.sampled_from(['flush', 'flush_older']), st.just(0), stamps)), max_size=80)


def trace(order, steps):
    """Everything observable: released items, rejections, counters and state after each."""
    got = []
    for k, (action, stream, stamp) in enumerate(steps):
        if action == 'push':
            released, reason = order.push(stream, stamp, k, ('extra', k))
        elif action == 'flush':
            released, reason = order.flush(), None
        else:
            released, reason = order.flush_older(stamp), None
        got.append((repr(released), reason, dict(order.counters), repr(order.released),
                    repr(order.last), order.pending))
    return got


@settings(max_examples=500, deadline=None)
@given(actions, st.sampled_from([0.001, 0.01, 0.05]))
def test_push_is_the_reference_push(steps, max_skew):
    assert trace(StampOrder(max_skew), steps) == trace(ReferenceOrder(max_skew), steps)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([ENCODER, COLOURS]), st.integers(0, 400)),
                max_size=200))
def test_kHz_like_streams_match_the_reference(arrivals):
    steps = [('push', s, t / 1000) for s, t in sorted(arrivals, key=lambda a: a[1] // 3)]
    assert trace(StampOrder(0.01), steps) == trace(ReferenceOrder(0.01), steps)
