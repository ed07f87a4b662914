"""Healthy sensors stay healthy when the cable goes back and forth over marks.

Found in the demo: a platform oscillating around a length made healthy sensors 'dead' (one
mark the simulator does not show on a passage was counted missed at every reversal over it)
and 'stuck' (across a reversal the drum comes back to the angle it had 0.2 s earlier, which
read as 'no motion')."""
import math
from pathlib import Path
import sys

import pytest

from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator

CONFIG = load_config('paper29')


@pytest.mark.parametrize('seed, initial_length', [(1, 13.1), (2, 14.2), (3, 15.3)])
def test_no_sensor_flagged_under_back_and_forth_motion(seed, initial_length):
    scenario = SimScenario.from_mapping({
        'initial_length': initial_length, 'seed': seed,
        'sensors': {'miss': 0.02, 'jitter': 0.002},
        'strain': {'amplitude': 0.0003, 'period': 30.0}})
    sim = WinchSimulator(CONFIG, scenario, seed=seed)
    est = LengthEstimator(CONFIG, EstimatorParams.from_mapping(
        {'coiled_at_zero': 62.0, 'path_length': 16.0}))
    dt = 0.01
    sample = sim.step(dt, 0.0)
    est.set_length(sample.true_length, 0.001)
    worst = 0.0
    for i in range(int(120 / dt)):
        t = i * dt
        command = 3.0 * math.sin(2 * math.pi * t / 17.0) + 1.5 * math.sin(2 * math.pi * t / 5.3)
        sample = sim.step(dt, command)
        out = est.on_encoder(sample.stamp, sample.angle)
        est.on_colours(sample.stamp, sample.rgb)
        if out is not None:
            worst = max(worst, abs(out.length - sample.true_length))
    assert est.counters['sensor_failures'] == 0, est.sensor_health()
    assert est.state.value == 'tracking'
    assert worst < 0.02


def test_a_colour_rising_at_rest_then_carried_by_the_drum_is_not_a_stuck_sensor():
    # A mark's edge read in the noise while the drum stands still, then the drum starts and
    # the mark passes: the pulse gives no event (its rise is not the edge), and the sensor
    # is not stuck, however long the slow passage takes; a colour held at rest is.
    from collections import deque

    from cable_vernier.core.tracking.pulses import PulseDetector, Stuck
    max_angle = (0.15 + 0.02) / 0.1        # stuck_travel + mark width, radius 0.1 m

    def run(angle_of):
        detector = PulseDetector(sensors=1, mark_width=0.02, nominal_radius=0.1,
                                 counts_per_rev=4096, glint_time=0.1, max_edge_step=0.0098)
        stamps = [i * 0.001 for i in range(1000)]          # 1 kHz encoder
        times, angles = deque(stamps), deque(angle_of(t) for t in stamps)
        found = []
        for t in stamps[390:]:             # the colour on from 0.39 s (at rest) to 0.7 s
            found += detector.reading(t, angle_of(t), [1 if t < 0.7 else 0], max_angle,
                                      times, angles)
        return found

    carried = run(lambda t: max(0.0, t - 0.4) * 0.1)       # 10 mm/s of cable from 0.4 s
    assert not [f for f in carried if isinstance(f, Stuck)], carried
    assert [f.void for f in carried] == ['no motion']      # discarded, not an event
    held = run(lambda t: 0.0)              # the drum never moves: stuck after a glint's time
    stuck = [f for f in held if isinstance(f, Stuck)]
    assert len(stuck) == 1 and 'longer than a glint' in stuck[0].reason, held


def test_a_pulse_sampled_too_sparsely_gives_no_event():
    # Readings 40 mm of cable apart across a 20 mm mark (5 Hz at 0.2 m/s): its centre is
    # known to about 8 mm, not to event_sigma: no event. The same mark read every 2 mm is one.
    from collections import deque

    from cable_vernier.core.tracking.pulses import PulseDetector, PulseEnd

    def run(step):
        detector = PulseDetector(sensors=1, mark_width=0.02, nominal_radius=0.1,
                                 counts_per_rev=4096, glint_time=0.1, max_edge_step=0.0098)
        speed = 0.2                                        # m/s of cable
        dt = step / speed
        stamps = [i * dt for i in range(int(5.0 / dt))]            # 1 m of cable
        angle_of = [t * speed / 0.1 for t in stamps]
        times, angles = deque(stamps), deque(angle_of)
        found = []
        for t, theta in zip(stamps, angle_of):
            on = 0.5 <= t * speed < 0.52 + 1e-9             # the mark from 0.50 to 0.52 m
            found += detector.reading(t, theta, [3 if on else 0], 10.0, times, angles)
        return [f for f in found if isinstance(f, PulseEnd)]

    dense = run(0.002)
    assert [f.void for f in dense] == [''] and abs(dense[0].theta * 0.1 - 0.51) < 0.002, dense
    sparse = run(0.04)
    assert [f.void for f in sparse] == ['sparse'], sparse


def test_colour_readings_too_sparse_for_the_drum_speed_publish_no_wrong_length():
    # 5 Hz colour readings at auto-init speed (0.2 m/s, a mark 20 mm wide): before, the
    # events placed centimetres off with a 2 mm sigma made 1481 of 1507 published lengths
    # wrong (up to 69 mm, 5.7 sigma).
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'bench'))
    import bench_safety
    row = bench_safety.run_case(30.0, 1, 'unknown', 5.0, 'paper29_60m')
    assert row['wrong_samples'] == 0 and row['wrong_declarations'] == 0, row


def test_marks_passed_between_sparse_readings_are_not_missed_events():
    # 20 Hz readings at 0.5 m/s (25 mm of cable between two, more than a 20 mm mark): the
    # marks that passed unseen do not make healthy sensors 'dead' (before: 4 of 6 were).
    scenario = SimScenario.from_mapping({
        'initial_length': 20.0, 'rate': 20.0, 'sensors': {'jitter': 0.001},
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
        'trajectory': [{'length': 30.0, 'speed': 0.5}, {'length': 22.0, 'speed': 0.5}]},
        CONFIG)
    sim = WinchSimulator(CONFIG, scenario, seed=3)
    est = LengthEstimator(CONFIG, EstimatorParams.from_mapping(
        {'coiled_at_zero': 62.0, 'path_length': 16.0}))
    first = True
    published = 0
    warned = False
    for s in sim.run(max_time=60.0):
        out = est.on_encoder(s.stamp, s.angle)
        if first:
            est.set_length(s.true_length, 0.001)
            first = False
        if out is not None:
            published += 1
            assert abs(out.length - s.true_length) < 3.0 * out.sigma
        est.on_colours(s.stamp, s.rgb)
        warned = warned or 'too sparse for the drum speed' in est.sparse_warning
    assert published > 300
    assert est.health.state == ['ok'] * 6, est.health.state
    # ... and the reason no event came is said (WARN on /diagnostics through the pipeline)
    assert est.counters['pulses_sparse'] >= 1 and warned


def test_a_mark_met_when_readings_resume_after_a_long_gap_gives_no_event():
    # Colour readings stop for longer than the encoder buffer while the drum turns, and
    # resume inside a mark: its rise is not an edge (before: an event up to half a mark off).
    from collections import deque

    from cable_vernier.core.tracking.pulses import PulseDetector, PulseEnd
    detector = PulseDetector(sensors=1, mark_width=0.02, nominal_radius=0.1,
                             counts_per_rev=4096, glint_time=0.1, max_edge_step=0.0098)
    speed = 0.2
    stamps = [i * 0.001 for i in range(3000)]
    times = deque(stamps[-500:], maxlen=500)             # the buffer: the last 0.5 s
    angles = deque((t * speed / 0.1 for t in times), maxlen=500)
    found = detector.reading(0.1, 0.1 * speed / 0.1, [0], 10.0, times, angles)  # long ago
    for t in stamps[2600:2800]:                          # resumes at 2.6 s inside a mark
        on = 0.519 <= t * speed < 0.54
        found += detector.reading(t, t * speed / 0.1, [3 if on else 0], 10.0, times, angles)
    ends = [f for f in found if isinstance(f, PulseEnd)]
    assert [f.void for f in ends] == ['sparse'], ends
