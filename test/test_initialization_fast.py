"""The robust filter's shortcuts for odometry (crossings counted incrementally on the event
pairs, the range check on the ends of the grid, updates skipped while nothing changed) give
bit for bit what the plain per-hypothesis computation gives, step after step, with small
odometry steps, reversals, stops, noisy events and a prior."""
import math

from pathlib import Path
import sys

from hypothesis import given, settings, strategies as st
import numpy as np

from cable_vernier.config_file import load_config
from cable_vernier.core.initialization import (RobustFilter, RobustParams, simulate_events,
                                               StreamNoise, wrong_tolerance)

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'bench'))
from init_reference import PlainRobustFilter  # noqa: E402


def same_state(fast, plain):
    assert np.array_equal(fast.L0, plain.L0)
    assert np.array_equal(fast.score, plain.score)
    for name in ('charged', 'crossed', 'assoc', 'misread'):
        assert np.array_equal(getattr(fast, name), getattr(plain, name)), name
    assert fast.posterior == plain.posterior or (math.isnan(fast.posterior)
                                                 and math.isnan(plain.posterior))
    assert fast.identified == plain.identified and fast.failed == plain.failed
    assert fast.length() == plain.length() and fast.sigma() == plain.sigma()
    assert fast.pruned_mass == plain.pruned_mass


TRUE_LENGTH = 30.0


def right(filt, config):
    """The identified length is the simulated one (both filters agreeing is not enough)."""
    return (abs(filt.initial_length() - TRUE_LENGTH) < wrong_tolerance(config)
            and abs(filt.length() - (TRUE_LENGTH + filt.travel)) < wrong_tolerance(config))


def drive(config, params, path, noise, seed, step):
    """Feed both filters the same odometry every ``step`` m of true travel and the same
    detections (the cable at 30 m at travel 0); compare after every call."""
    stream = simulate_events(config, TRUE_LENGTH, path=path, noise=noise, seed=seed)
    fast, plain = RobustFilter(config, params), PlainRobustFilter(config, params)
    fast.reset()
    plain.reset()
    events = sorted(stream.events, key=lambda e: e.along)
    odometry = []                   # (cable moved so far, travel) every ``step``
    walked = 0.0
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(abs(b - a) / step))
        odometry += [(walked + abs(b - a) * k / n, a + (b - a) * k / n) for k in range(1, n + 1)]
        walked += abs(b - a)
    items = [(along, 1, travel) for along, travel in odometry]
    items += [(e.along, 0, e) for e in events]
    items.sort(key=lambda item: (item[0], item[1]))
    checked = 0
    for _, kind, item in items:
        if kind == 1:
            fast.on_odometry(item)
            plain.on_odometry(item)
        else:
            for f in (fast, plain):
                f.on_odometry(item.travel)
                f.on_event(item.travel, item.sensor, item.colour)
        same_state(fast, plain)
        checked += 1
        if fast.failed:
            break
    return checked, fast


def test_small_steps_with_reversals_match_the_plain_filter():
    config = load_config('paper29')
    params = RobustParams(misread=0.05, miss=0.05, spurious=0.01)
    path = [0.0, -1.3, -0.6, -3.5, -3.5001, -2.0, -6.0]
    checked, fast = drive(config, params, path, StreamNoise(0.05, 0.05, 0.01), 3, 0.002)
    assert checked > 4000
    # the shortcuts were taken (the test would not show anything otherwise)
    assert fast._edges is not None
    assert fast.identified and right(fast, config)


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10**6), st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=4),
       st.sampled_from([0.001, 0.004, 0.03]), st.booleans())
def test_random_motions_match_the_plain_filter(seed, moves, step, prior):
    config = load_config('paper29')
    params = RobustParams(misread=0.05, miss=0.05, spurious=0.01,
                          prior_length=31.0 if prior else None,
                          prior_sigma=0.5 if prior else None)
    path = [0.0]
    for m in moves:
        path.append(path[-1] + m)
    if len(set(path)) < 2:
        path.append(-1.0)
    _, fast = drive(config, params, path, StreamNoise(0.05, 0.05, 0.01), seed, step)
    assert not fast.identified or right(fast, config)     # these motions may be too short


def test_clean_model_at_the_physical_ends_matches_the_plain_filter():
    # Hypotheses leave the range every few steps here (keep, then a full recount).
    config = load_config('paper40')
    params = RobustParams.clean()
    _, fast = drive(config, params, [0.0, -8.0, -2.0], StreamNoise(), 0, 0.003)
    assert fast.identified and right(fast, config)
