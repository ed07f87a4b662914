"""Length tracking: simulator, colour classification and LengthEstimator (core, no ROS)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cable_vernier.config_file import load_config
from cable_vernier.core.colors import ColourClassifier
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import (EstimatorParams, EstimatorState, LengthEstimator)
from cable_vernier.core.simulator import SimScenario, WinchSimulator, unwrap_count

CONFIG = load_config('paper29')


def scenario(**overrides) -> SimScenario:
    data = {'initial_length': 20.0, 'rate': 200.0,
            'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
            'sensors': {'jitter': 0.001},
            'trajectory': [{'length': 24.0, 'speed': 0.5}]}
    data.update(overrides)
    return SimScenario.from_mapping(data, CONFIG)


def params(sc: SimScenario, **overrides) -> EstimatorParams:
    return EstimatorParams(coiled_at_zero=sc.drum.coiled_at_zero,
                           path_length=sc.drum.path_length, **overrides)


def drive(sim: WinchSimulator, est: LengthEstimator, known_length: bool = True,
          max_time: float = 1e4):
    """Run the scripted trajectory through the estimator; (true, estimate) per tracked sample."""
    out = []
    first = True
    for s in sim.run(max_time=max_time):
        sample = est.on_encoder(s.stamp, s.angle)
        if first and known_length:
            est.set_length(s.true_length, 0.001)
            first = False
        est.on_colours(s.stamp, s.rgb)
        if sample is not None:
            out.append((s.stamp, s.true_length, sample.length, s.layer))
    return np.array(out)


# Simulator ------------------------------------------------------------------------------------
def test_simulator_same_seed_same_output_and_other_seed_differs():
    sc = scenario(sensors={'misread': 0.1, 'jitter': 0.002})
    runs = []
    for seed in (3, 3, 4):
        sim = WinchSimulator(CONFIG, sc, seed=seed)
        rgb = []
        for _ in range(400):
            s = sim.step(0.005, 5.0)
            rgb.append(s.rgb.copy())
        runs.append((np.array(rgb), s.true_length, s.encoder_count))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert runs[0][1:] == runs[1][1:]
    assert not np.array_equal(runs[0][0], runs[2][0])


def test_simulator_encoder_wraps_and_acceleration_is_limited():
    sc = scenario(encoder_bits=12, max_acceleration=10.0)
    sim = WinchSimulator(CONFIG, sc)
    first = sim.step(0.01, 50.0)
    assert first.true_angle == pytest.approx(0.5 * 10.0 * 0.01 ** 2)
    previous, unwrapped = first.encoder_count, first.encoder_count
    for _ in range(300):
        s = sim.step(0.01, 14.0)
        assert 0 <= s.encoder_count < 4096
        unwrapped = unwrap_count(previous, s.encoder_count, unwrapped, 12)
        previous = s.encoder_count
    assert unwrapped * 2 * math.pi / 4096 == pytest.approx(s.angle)
    assert s.angle > 2 * math.pi      # more than one wrap of a 12-bit counter at 4096 cpr


def test_simulator_layers_change_the_radius():
    sim = WinchSimulator(CONFIG, scenario())
    r0 = sim.drum.radius(0)
    phi_layer1 = 2 * math.pi * sim.drum.turns_per_layer
    # Past the crossover of layer 1 the cable per radian is one cable diameter more.
    slope = (sim.coiled(phi_layer1 + 10.0) - sim.coiled(phi_layer1 + 9.0))
    assert slope == pytest.approx(r0 + CONFIG.drum.cable_diameter)


def test_scenario_errors_name_the_key():
    with pytest.raises(ConfigError) as err:
        SimScenario.from_mapping({'sensors': {'misread': 2.0}}, CONFIG)
    assert err.value.key == 'sensors.misread'
    with pytest.raises(ConfigError) as err:
        SimScenario.from_mapping({'failures': [{'sensor': 9, 'mode': 'dead', 'start': 1}]},
                                 CONFIG)
    assert err.value.key == 'failures[0].sensor'
    with pytest.raises(ConfigError) as err:
        SimScenario.from_mapping({'trajectory': [{'lenght': 3}]}, CONFIG)
    assert err.value.key == 'trajectory[0]'


# Colours --------------------------------------------------------------------------------------
def test_colour_classifier_hysteresis_and_ids():
    clf = ColourClassifier(CONFIG.palette, 1, background=(25, 25, 25))
    red = CONFIG.colour(1).rgb
    assert clf.classify_rgb([(25, 25, 25)]) == [0]
    assert clf.classify_rgb([red]) == [1]
    # 40 % of the way from red to the background: stays red (hysteresis) ...
    half = tuple(round(0.6 * a + 0.4 * b) for a, b in zip(red, (25, 25, 25)))
    assert clf.classify_rgb([half]) == [1]
    clf.reset()
    # ... but does not enter red from no mark.
    assert clf.classify_rgb([half]) == [0]
    ids, bad = clf.classify_ids([7])
    assert ids == [0] and bad == 1


# Estimator ------------------------------------------------------------------------------------
def test_tracking_follows_the_true_length_between_and_at_events():
    sc = scenario()
    data = drive(WinchSimulator(CONFIG, sc, seed=1), LengthEstimator(CONFIG, params(sc)))
    error = data[:, 2] - data[:, 1]
    assert len(data) > 1000
    assert np.max(np.abs(error)) < 0.01
    assert np.sqrt(np.mean(error ** 2)) < 0.004


def test_bad_input_is_counted_never_raised():
    est = LengthEstimator(CONFIG)
    est.on_encoder(0.0, 0.0)
    est.on_encoder(math.nan, 1.0)
    est.on_encoder(-1.0, 0.0)                 # time going backwards
    est.on_encoder('x', 0.0)
    est.on_colours(0.0, np.zeros((2, 3), dtype=np.uint8))     # wrong shape
    est.on_colours(0.01, np.zeros((6, 3), dtype=np.float64))  # wrong type
    est.on_colours(0.02, [1, 2, 3, 1, 2, 99])                 # 99 is not a palette id
    est.set_length(math.inf)
    assert est.counters['bad_input'] == 7
    assert est.state == EstimatorState.INITIALIZING
