"""LengthEstimator.feed (the batch entry point replay uses) against the per-input calls the
live node makes: feed is a driver loop over those calls, so this checks the loop (indices,
events popped per input, rows and angles by reference, batches cut anywhere): every length
sample, event, counter and transition must be the same, float for float, on simulator runs
with misreads, missed and spurious marks, a dead sensor, reversals, layer changes and bad
inputs mixed in."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from cable_vernier.core.tracking.identify import Identification

CONFIG = load_config('paper29')
RATE = 500.0


def sim_inputs(seed: int, seconds: float, colour_offset: float = 0.0,
               bad: bool = True, speed: float = 12.0
               ) -> tuple[list[tuple[int, float, object]], object]:
    """(kind, stamp, value) in processing order (encoder first at equal stamps): coiling
    with two reversals, noisy sensors, sensor 3 dead for a while, and bad inputs."""
    sc = SimScenario.from_mapping({
        'initial_length': 40.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
        'sensors': {'misread': 0.02, 'miss': 0.02, 'spurious': 0.01, 'jitter': 0.002},
        # (dead long enough to miss 3 of its marks: until issue 13 the misses of every sensor
        # while confirming were counted at publication, one of them towards this)
        'failures': [{'sensor': 3, 'mode': 'dead', 'start': 6.0, 'end': 12.0}]}, CONFIG)
    sim = WinchSimulator(CONFIG, sc, seed=seed)
    rng = np.random.default_rng(seed)
    items: list[tuple[int, float, object]] = []
    steps = int(seconds * RATE)
    for n in range(steps):
        t = n / RATE
        velocity = speed if (0.45 < t / seconds < 0.5 or 0.8 < t / seconds < 0.83) else -speed
        s = sim.step(1.0 / RATE, velocity)
        stamp = 100.0 + s.stamp
        items.append((0, stamp, s.angle))
        items.append((1, stamp + colour_offset, s.rgb.copy()))
        if bad and rng.random() < 0.004:
            choice = rng.integers(5)
            if choice == 0:
                items.append((0, stamp, s.angle + 0.01))          # same stamp again
            elif choice == 1:
                items.append((0, stamp + 1e-4, math.nan))         # not a number
            elif choice == 2:
                items.append((1, stamp - 0.5, s.rgb.copy()))      # colour going back
            elif choice == 3:
                items.append((1, stamp + 2e-4, np.zeros((2, 3), np.uint8)))   # wrong shape
            else:
                items.append((1, stamp + 2e-4, np.zeros(CONFIG.mast.sensors, np.uint8)))
    if bad:
        # An encoder jump late in the run (the length is lost and identified again).
        at = int(0.9 * len(items))
        while items[at][0] != 0:
            at += 1
        items.insert(at + 1, (0, items[at][1] + 1e-4, items[at][2] + 50.0))
    items.sort(key=lambda item: (item[1], item[0]))
    return items, sc


class Recorded:
    """The identification filter, with every odometry and event call logged (its inputs
    must be the same floats on both paths, not only what it decides)."""

    def __init__(self, inner, log: list) -> None:
        self._inner = inner
        self._log = log

    def on_odometry(self, travel):
        self._log.append(('odometry', travel))
        return self._inner.on_odometry(travel)

    def on_event(self, travel, sensor, colour):
        self._log.append(('event', travel, sensor, colour))
        return self._inner.on_event(travel, sensor, colour)

    def __getattr__(self, name):
        return getattr(self._inner, name)


class RecordingIdentification(Identification):
    def __init__(self, *args, **kwargs) -> None:
        self.calls: list = []
        super().__init__(*args, **kwargs)

    def make_filter(self, latest):
        return Recorded(super().make_filter(latest), self.calls)


class RecordingEstimator(LengthEstimator):
    identification_type = RecordingIdentification

    @property
    def filter_calls(self) -> list:
        return self.identify.calls


def per_input(est: LengthEstimator, items) -> tuple[list, list]:
    samples, events = [], []
    for i, (kind, stamp, value) in enumerate(items):
        if kind == 0:
            sample = est.on_encoder(stamp, value)
            if sample is not None:
                samples.append((i, sample))
        else:
            est.on_colours(stamp, value)
        popped = est.pop_events()
        if popped:
            events.append((i, popped))
    return samples, events


def batched(est: LengthEstimator, items, cuts: list[int]) -> tuple[list, list]:
    """feed() over the items split at ``cuts``; rows as one array where they all fit."""
    samples, events = [], []
    bounds = [0, *cuts, len(items)]
    for a, b in zip(bounds, bounds[1:]):
        chunk = items[a:b]
        kinds = np.array([k for k, _, _ in chunk], dtype=np.int8)
        stamps = np.array([t for _, t, _ in chunk])
        angles = [v if k == 0 else 0.0 for k, _, v in chunk]
        rows = [v for k, _, v in chunk if k == 1]
        refs, e, c = [], 0, 0
        for k, _, _ in chunk:
            refs.append(e if k == 0 else c)
            e += k == 0
            c += k == 1
        refs = np.array([j if k == 0 else r for j, ((k, _, _), r) in
                         enumerate(zip(chunk, refs))])
        angles = np.array(angles, dtype=np.float64)
        if all(r.shape == rows[0].shape for r in rows):
            rows = np.array(rows)
        result = est.feed(kinds, stamps, refs, angles, rows)
        samples += [(a + i, s) for i, s in result.samples()]
        events += [(a + i, ev) for i, ev in result.events]
    return samples, events


def same(items, params: EstimatorParams, cuts: list[int], set_length: float | None = None,
         min_samples: int = 1000):
    reference = RecordingEstimator(CONFIG, params)
    fast = RecordingEstimator(CONFIG, params)
    if set_length is not None:
        reference.set_length(set_length)
        fast.set_length(set_length)
    expected = per_input(reference, items)
    got = batched(fast, items, cuts)
    assert len(expected[0]) > min_samples  # it tracked
    assert got[0] == expected[0]           # LengthSample: float == on every field
    assert got[1] == expected[1]
    assert fast.counters == reference.counters
    assert fast.filter_calls == reference.filter_calls
    assert reference.filter_calls or set_length is not None
    assert fast.transitions == reference.transitions
    assert fast.status() == pytest.approx(reference.status(), nan_ok=True)
    assert repr(fast.status()) == repr(reference.status())
    assert fast.sensor_health() == reference.sensor_health()
    # and the state the next input meets
    for name in ('_pending', '_times', '_angles'):
        assert list(getattr(fast, name)) == list(getattr(reference, name)), name
    for name in ('_velocity', '_travel', '_last_colour_stamp'):
        assert getattr(fast, name) == getattr(reference, name), name
    assert fast.identify.fed == reference.identify.fed
    assert fast.pulses.on == reference.pulses.on
    assert fast.classifier.state == reference.classifier.state
    return reference, fast


@pytest.mark.parametrize('seed', [1, 2])
def test_feed_is_the_per_input_path_with_layers_and_bad_inputs(seed):
    items, sc = sim_inputs(seed, 16.0)
    params = EstimatorParams(coiled_at_zero=sc.drum.coiled_at_zero,
                             path_length=sc.drum.path_length)
    rng = np.random.default_rng(seed)
    cuts = sorted(set(rng.integers(1, len(items), 6).tolist()))
    reference, fast = same(items, params, cuts)
    c = reference.counters
    # The run went through what it is meant to exercise.
    assert c['events_used'] > 20 and c['bad_input'] > 0 and c['sensor_failures'] >= 1
    assert c['layer_changes'] > 0 and c['encoder_jumps'] >= 1 and c['lost'] >= 1


@pytest.mark.parametrize('error', [-8.0, 8.0])
def test_feed_when_a_wrong_drum_geometry_is_dropped(error):
    # coiled_at_zero metres off: the events make the estimator drop the predicted layers
    # part way through; feed must switch with it. (3 m off is refitted now, not dropped: a
    # drum of the configured kind, its turns and first radius moved, fits the change seen.)
    items, sc = sim_inputs(4, 16.0, bad=False)
    params = EstimatorParams(coiled_at_zero=sc.drum.coiled_at_zero + error,
                             path_length=sc.drum.path_length)
    reference, fast = same(items, params, [len(items) // 2])
    assert reference.geometry_dropped and fast.geometry_dropped
    assert fast.status()['layer_geometry'] == 'dropped'


def test_feed_without_layer_geometry_and_colour_readings_between_encoder_samples():
    # Colour stamps 0.3 ms after their encoder sample: every reading waits for the next one.
    items, _ = sim_inputs(3, 10.0, colour_offset=3e-4, bad=False)
    same(items, EstimatorParams(), [len(items) // 3, len(items) // 2 + 1])


def test_feed_with_colour_latency_slowly():
    """Colour latency: readings are placed between encoder samples (interpolated angles),
    and at 4 rad/s the identification filter is fed every few samples, not every one."""
    items, sc = sim_inputs(6, 16.0, bad=False, speed=4.0)
    params = EstimatorParams(colour_latency=0.0013, coiled_at_zero=62.0, path_length=16.0)
    same(items, params, [len(items) // 4], min_samples=200)


def test_feed_from_a_length_set_by_hand_one_batch():
    items, sc = sim_inputs(4, 6.0, bad=False)
    sim = WinchSimulator(CONFIG, SimScenario.from_mapping({
        'initial_length': 40.0, 'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0}},
        CONFIG), seed=4)
    start = sim.step(1e-6, 0.0).true_length
    same(items, EstimatorParams(coiled_at_zero=62.0, path_length=16.0), [], set_length=start)


def test_feed_of_class_id_rows():
    """mono8 sensors give class ids: the same through feed."""
    items, _ = sim_inputs(5, 8.0, bad=False)
    est = LengthEstimator(CONFIG)
    ids = []
    for kind, stamp, value in items:
        if kind == 1:
            # what a self-classifying sensor would send: the classifier's ids
            value = np.array(est.classifier.classify_rgb(value.tolist()), dtype=np.uint8)
        ids.append((kind, stamp, value))
    same(ids, EstimatorParams(), [len(ids) // 2])
