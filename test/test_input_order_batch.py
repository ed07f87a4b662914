"""BatchOrder (offline replay) against StampOrder (the live node): the same releases after
every push, the same rejections, the same flushes, on random arrivals with late and
backwards inputs, split at random into batches."""
from hypothesis import given, settings, strategies as st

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
        got_status += status
        got_counts += [len(got_out) + c for c in counts]
        got_out += out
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
    assert status == [0, 0, 0, 0, 2, 1]
    assert out == [0, 1, 2] and counts == [0, 1, 2, 3, 3, 3]
