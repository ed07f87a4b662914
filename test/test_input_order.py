"""StampOrder: the estimator's input order is a function of the two streams, not of how they
interleave on arrival (live node) or in storage (bag)."""
from hypothesis import given, settings, strategies as st
import pytest

from cable_vernier.core.input_order import COLOURS, ENCODER, StampOrder


def run(order, arrivals):
    out = []
    for stream, stamp, value in arrivals:
        released, _ = order.push(stream, stamp, value)
        out += released
    out += order.flush()
    return [(i.stream, i.stamp, i.value) for i in out]


@st.composite
def two_streams_with_delays(draw):
    """Two stamp-ordered streams on a 1 ms grid, each message delayed by < 20 ms."""
    n_enc = draw(st.integers(1, 40))
    n_col = draw(st.integers(0, 40))
    enc = sorted(draw(st.lists(st.integers(0, 200), min_size=n_enc, max_size=n_enc)))
    col = sorted(draw(st.lists(st.integers(0, 200), min_size=n_col, max_size=n_col)))
    messages = [(ENCODER, t / 1000, ('e', i)) for i, t in enumerate(enc)] + \
        [(COLOURS, t / 1000, ('c', i)) for i, t in enumerate(col)]
    delays = draw(st.lists(st.integers(0, 19), min_size=len(messages),
                           max_size=len(messages)))
    arrival = [m[1] + d / 1000 for m, d in zip(messages, delays)]
    # each stream stays in order on its own topic
    for stream in (ENCODER, COLOURS):
        idx = [i for i, m in enumerate(messages) if m[0] == stream]
        times = sorted(arrival[i] for i in idx)
        for rank, (i, t) in enumerate(zip(idx, times)):
            arrival[i] = t + rank * 1e-9
    keys = draw(st.permutations(range(len(messages))))  # ties in arrival broken at random
    order = sorted(range(len(messages)), key=lambda i: (arrival[i], keys[i]))
    return messages, [messages[i] for i in order]


@settings(max_examples=300, deadline=None)
@given(two_streams_with_delays())
def test_any_interleaving_within_the_skew_gives_the_stamp_order(case):
    messages, arrivals = case
    order = StampOrder(max_skew=0.05)
    got = run(order, arrivals)
    expected = sorted(messages, key=lambda m: (m[1], m[0], m[2][1]))
    assert got == expected
    assert order.counters == {'backwards': 0, 'late': 0}


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([ENCODER, COLOURS]), st.integers(0, 50)),
                max_size=60))
def test_any_arrival_gives_a_sorted_output_and_loses_nothing_silently(arrivals):
    order = StampOrder(max_skew=0.01)
    got = run(order, [(s, t / 1000, k) for k, (s, t) in enumerate(arrivals)])
    keys = [(t, s) for s, t, _ in got]
    assert keys == sorted(keys)
    assert len(got) + order.counters['backwards'] + order.counters['late'] == len(arrivals)


def test_equal_stamps_encoder_first_and_release_points():
    order = StampOrder(max_skew=1.0)
    released, _ = order.push(COLOURS, 1.0, 'c1')
    assert released == []                       # an encoder sample of stamp 1.0 may still come
    released, _ = order.push(ENCODER, 1.0, 'e1')
    assert [i.value for i in released] == ['e1']  # c1 waits: another e1-stamped sample may come
    released, _ = order.push(ENCODER, 1.001, 'e2')
    assert [i.value for i in released] == ['c1']
    assert order.push(ENCODER, 0.5, 'old') == ([], 'backwards')
    assert order.push(COLOURS, 0.9, 'old') == ([], 'backwards')
    assert order.pending == 1
    order = StampOrder(max_skew=0.01)
    released = [order.push(ENCODER, k * 0.01, k)[0] for k in range(6)]
    assert [i.value for r in released for i in r] == [0, 1, 2, 3, 4]   # colours are silent
    assert order.push(COLOURS, 0.02, 'c') == ([], 'late')
    assert order.counters == {'backwards': 0, 'late': 1}


def test_a_silent_stream_holds_back_at_most_max_skew():
    order = StampOrder(max_skew=0.1)
    out = []
    for k in range(300):
        out += order.push(ENCODER, k * 0.001, k)[0]
    assert out and out[-1].stamp == pytest.approx(0.299 - 0.1, abs=0.0011)
    assert [i.value for i in order.flush_older(0.25)][-1] == 249
    with pytest.raises(ValueError):
        StampOrder(max_skew=0)
