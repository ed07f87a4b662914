"""Issue 13, the mast and the cable as built: colour flicker at rest, sensors mounted off
k dm and marks printed off their places (simulated with ``core.sim_tolerances``), learned
online by ``core.tracking.calibration``.

Each test pins a symptom seen on bags of an independent winch model: healthy sensors called
'stuck' when the colour flickered at rest; lengths 37 mm off and the right drum geometry
dropped with sensors 4 mm off and marks 3 mm off."""
import math

import numpy as np
import pytest

from cable_vernier.config_file import load_config, load_scenario
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import EstimatorParams, EstimatorState, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from cable_vernier.core.tracking.calibration import Calibration

CONFIG = load_config('paper29')


def scenario(**overrides) -> SimScenario:
    data = {'initial_length': 20.5, 'rate': 500.0, 'seed': 3,
            'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
            'sensors': {'jitter': 0.001},
            'trajectory': [{'length': 24.0, 'speed': 0.5}]}
    data.update(overrides)
    return SimScenario.from_mapping(data, CONFIG)


def run(sc: SimScenario, params: EstimatorParams, known: bool = True):
    """(stamp, true length, estimate, sigma, travel) per published sample, the estimator."""
    est = LengthEstimator(CONFIG, params)
    out = []
    travel = 0.0
    last = None
    for i, s in enumerate(WinchSimulator(CONFIG, sc, seed=sc.seed).run()):
        sample = est.on_encoder(s.stamp, s.angle)
        if i == 0 and known:
            est.set_length(s.true_length, 0.001)
        est.on_colours(s.stamp, s.rgb)
        if last is not None:
            travel += abs(s.true_length - last)
        last = s.true_length
        if sample is not None:
            out.append((s.stamp, s.true_length, sample.length, sample.sigma, travel))
    return np.array(out), est


# Flicker ----------------------------------------------------------------------------------
# Event lengths of paper29: rho = 2 n + 2.4 (k - 1): at 20.0 m sensor 1 faces mark 19, at
# 13.6 m sensor 5 faces mark 25 (the drum stops with the mark under the sensor).
@pytest.mark.parametrize('stop', [20.0, 13.6])
def test_colour_flicker_at_rest_is_counted_not_a_stuck_sensor(stop):
    sc = scenario(initial_length=stop + 1.5, tolerances={'flicker': 0.1},
                  trajectory=[{'length': stop, 'speed': 0.5}, {'wait': 4.0},
                              {'length': stop - 1.5, 'speed': 0.5}, {'wait': 1.0},
                              {'length': stop + 0.5, 'speed': 0.5}])
    data, est = run(sc, EstimatorParams(coiled_at_zero=62.0, path_length=16.0))
    assert est.counters['sensor_failures'] == 0, est.sensor_health()
    assert est.sensor_health() == ['ok'] * 6
    assert est.counters.get('colour_flicker', 0) > 100      # seen, and counted
    assert est.state == EstimatorState.TRACKING
    assert np.max(np.abs(data[:, 2] - data[:, 1])) < 0.005


def test_flicker_while_moving_splits_no_pulse():
    # A misread sample inside a passing mark is a vote, not the end of one pulse and the
    # start of another (which gave two events at wrong centres).
    sc = scenario(initial_length=15.0, tolerances={'flicker': 0.1},
                  trajectory=[{'length': 25.0, 'speed': 0.5}])
    data, est = run(sc, EstimatorParams(coiled_at_zero=62.0, path_length=16.0))
    assert est.counters['events_rejected'] <= 1
    assert est.counters['sensor_failures'] == 0
    assert np.max(np.abs(data[:, 2] - data[:, 1])) < 0.005


def test_a_sensor_stuck_on_another_colour_over_a_mark_at_rest_is_still_found():
    # At rest over mark 19 (colour 1), sensor 1 sticks on colour 2: at rest that cannot be
    # told from flicker; once the drum moves it is a mark travelling with the cable: stuck.
    sc = scenario(initial_length=21.5, tolerances={'flicker': 0.05},
                  failures=[{'sensor': 1, 'mode': 'stuck', 'start': 4.0, 'end': 30.0,
                             'colour': 2}],
                  trajectory=[{'length': 20.0, 'speed': 0.5}, {'wait': 3.0},
                              {'length': 23.0, 'speed': 0.5}])
    data, est = run(sc, EstimatorParams(coiled_at_zero=62.0, path_length=16.0))
    assert est.sensor_health()[0] == 'stuck'
    assert est.sensor_health()[1:] == ['ok'] * 5
    assert np.max(np.abs(data[:, 2] - data[:, 1])) < 0.005


# Simulated tolerances ---------------------------------------------------------------------
def test_tolerances_move_every_event_by_the_sensor_offset_plus_the_mark_error():
    offsets = [0.004, -0.003, 0.0, 0.002, -0.004, 0.001]
    sc = scenario(initial_length=16.5, sensors={'jitter': 0.0, 'rgb_noise': 0.0},
                  tolerances={'sensor_offsets': offsets, 'mark_errors': [0.003] * 29},
                  trajectory=[{'length': 21.0, 'speed': 0.2}])
    sim = WinchSimulator(CONFIG, sc, seed=0)
    seen: dict[int, list[float]] = {}
    rise = [0.0] * 6
    on = [False] * 6
    for s in sim.run():
        lit = s.rgb.max(axis=1) > 120
        for k in range(6):
            if lit[k] and not on[k]:
                rise[k] = s.true_length
            if on[k] and not lit[k]:
                seen.setdefault(k + 1, []).append(0.5 * (rise[k] + s.true_length))
            on[k] = bool(lit[k])
    assert sum(len(v) for v in seen.values()) >= 10
    # Each mark's centre passes sensor k at rho(k1, k) + o_k + m_k1, rho = 2 n + 2.4 (k - 1).
    for k, centres in seen.items():
        for centre in centres:
            nominal = min((2 * n + 2.4 * (k - 1) for n in range(29)),
                          key=lambda r: abs(r - centre))
            assert centre - nominal == pytest.approx(offsets[k - 1] + 0.003, abs=0.0005)


def test_tolerances_are_validated():
    with pytest.raises(ConfigError, match='tolerances.sensor_offsets'):
        scenario(tolerances={'sensor_offsets': [0.001, 0.002]})
    with pytest.raises(ConfigError, match='tolerances.flicker'):
        scenario(tolerances={'flicker': 2.0})
    with pytest.raises(ConfigError, match='tolerances.mark_error_max'):
        scenario(tolerances={'mark_errors': [0.0] * 29, 'mark_error_max': 0.003})
    with pytest.raises(ConfigError, match='tolerances.colour'):
        scenario(tolerances={'colour': 1})
    drawn = scenario(tolerances={'sensor_offset_max': 0.004}).tolerances
    assert len(drawn.sensor_offsets) == 6 and max(map(abs, drawn.sensor_offsets)) <= 0.004
    assert scenario().tolerances.sensor_offsets == ()
