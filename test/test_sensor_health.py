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
