"""BatchOrder (offline replay) against StampOrder (the live node): the same releases after
every push, the same rejections, the same flushes, on random arrivals with late and
backwards inputs, split at random into batches."""
from hypothesis import given, settings, strategies as st
import numpy as np

from cable_vernier.core.input_order import BatchOrder, COLOURS, ENCODER, StampOrder


@st.composite
def arrivals(draw):
    n = draw(st.integers(0, 80))
    streams = draw(st.lists(st.sampled_from([ENCODER, COLOURS]), min_size=n, max_size=n))
    # mostly increasing stamps on a 1 ms grid, with jitter, repeats and some going back
    steps = draw(st.lists(st.integers(-30, 12), min_size=n, max_size=n))
    stamps, t = [], 0
    for s in steps:
        t += s if s >= -3 else 0
        stamps.append(round(t / 1000, 3) if s >= -25 else round((t - 150) / 1000, 3))
    cuts = sorted(draw(st.lists(st.integers(0, n), max_size=4)))
    flushes = set(draw(st.lists(st.integers(0, len(cuts)), max_size=2)))
    skew = draw(st.sampled_from([0.002, 0.01, 0.1]))
    return streams, stamps, cuts, flushes, skew


@settings(max_examples=400, deadline=None)
@given(arrivals())
def test_batch_order_is_stamp_order(case):
    streams, stamps, cuts, flushes, skew = case
    reference = StampOrder(skew)
    expected_status, expected_counts, expected_out = [], [], []
    batch = BatchOrder(skew)
    got_status, got_counts, got_out = [], [], []
    bounds = [0, *cuts, len(streams)]
    for part, (a, b) in enumerate(zip(bounds, bounds[1:])):
        for p in range(a, b):
            released, rejected = reference.push(streams[p], stamps[p], p)
            expected_status.append({None: 0, 'backwards': 1, 'late': 2}[rejected])
            expected_out += [i.value for i in released]
            expected_counts.append(len(expected_out))
        status, counts, out = batch.push_many(streams[a:b], stamps[a:b])
        got_status += status.tolist()
        got_counts += [len(got_out) + c for c in counts.tolist()]
        got_out += out.tolist()
        if part in flushes:
            expected_out += [i.value for i in reference.flush()]
            got_out += batch.flush()
        assert sorted(batch.holding()) == sorted(i.value for i in reference.heap)
    assert got_status == expected_status
    assert got_counts == expected_counts
    assert got_out == expected_out
    assert batch.released == reference.released
    assert batch.flush() == [i.value for i in reference.flush()]


def test_a_late_and_a_backwards_input_are_named():
    batch = BatchOrder(0.01)
    status, counts, out = batch.push_many(
        [ENCODER, COLOURS, ENCODER, ENCODER, COLOURS, ENCODER],
        [1.0, 1.0, 1.02, 1.05, 1.01, 1.03])
    assert status.tolist() == [0, 0, 0, 0, 2, 1]
    assert out.tolist() == [0, 1, 2] and counts.tolist() == [0, 1, 2, 3, 3, 3]


def test_regular_streams_take_the_array_path():
    """Two streams with jitter and a lagging colour stream: no rejection, so push_many
    works with arrays, and gives StampOrder's releases."""
    rng = np.random.default_rng(3)
    stamps = np.round(np.arange(2000) * 1e-3, 6).tolist()
    merged = []
    for stream, lag in ((ENCODER, 0.0), (COLOURS, 0.03)):
        # each topic delivers in order; arrival = stamp + lag + jitter, kept increasing
        arrival = np.sort(np.array(stamps) + lag + rng.uniform(0, 2e-3, len(stamps)))
        merged += [(stream, t, a) for t, a in zip(stamps, arrival.tolist())]
    merged.sort(key=lambda m: m[2])
    streams = [m[0] for m in merged]
    times = [m[1] for m in merged]
    reference = StampOrder(0.1)
    expected = []
    counts = []
    for p, (s, t) in enumerate(zip(streams, times)):
        released, rejected = reference.push(s, t, p)
        assert rejected is None
        expected += [i.value for i in released]
        counts.append(len(expected))
    batch = BatchOrder(0.1)
    got, got_counts = [], []
    for a in range(0, len(streams), 700):
        status, c, out = batch.push_many(streams[a:a + 700], times[a:a + 700])
        assert status.tolist() == [0] * len(status)
        got_counts += [len(got) + k for k in c.tolist()]
        got += out.tolist()
    assert batch.fast_batches == 6
    assert got == expected and got_counts == counts
    assert got + batch.flush() == expected + [i.value for i in reference.flush()]
