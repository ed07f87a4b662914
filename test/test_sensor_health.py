"""Healthy sensors stay healthy when the cable goes back and forth over marks.

Found in the demo: a platform oscillating around a length made healthy sensors 'dead' (one
mark the simulator does not show on a passage was counted missed at every reversal over it)
and 'stuck' (across a reversal the drum comes back to the angle it had 0.2 s earlier, which
read as 'no motion')."""
import math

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
                                 counts_per_rev=4096, glint_time=0.1)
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
