"""Issue 13, the mast and the cable as built: colour flicker at rest, sensors mounted off
k dm and marks printed off their places (simulated with ``core.sim_tolerances``), learned
online by ``core.tracking.calibration``.

Each test pins a symptom seen on bags of an independent winch model: healthy sensors called
'stuck' when the colour flickered at rest; lengths 37 mm off and the right drum geometry
dropped with sensors 4 mm off and marks 3 mm off."""
import math
import re

import numpy as np
import pytest

from cable_vernier.config_file import load_config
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


# Learned online -----------------------------------------------------------------------------
# The tolerances: sensors up to 4 mm from k dm, marks up to 3 mm from their places.
OFFSETS = [0.004, -0.0035, 0.001, -0.004, 0.0025, -0.001]
MARK_ERRORS = [float(v) for v in np.random.default_rng(5).uniform(-0.003, 0.003, 29)]
# Learned with the default priors (2 mm, 1.5 mm); 'fixed': the nominal mast and cable,
# not checked against the events; 'stated': the same, checked (the default).
STATED = {'sensor_offset_sigma': 0.0, 'mark_error_sigma': 0.0}
FIXED = {**STATED, 'calibration_alarm': 0.0}


def built_scenario() -> SimScenario:
    """The drum as configured, the mast and the cable as built; 214 m of travel."""
    return scenario(initial_length=30.0, rate=250.0, seed=4,
                    sensors={'jitter': 0.002, 'misread': 0.02, 'miss': 0.02,
                             'spurious': 0.01},
                    tolerances={'sensor_offsets': OFFSETS, 'mark_errors': MARK_ERRORS,
                                'flicker': 0.02},
                    trajectory=[{'length': 28.0, 'speed': 0.3}, {'length': 58.0, 'speed': 0.8},
                                {'length': 8.0, 'speed': 1.0}, {'length': 58.0, 'speed': 1.0},
                                {'length': 8.0, 'speed': 1.0}, {'length': 40.0, 'speed': 1.0}])


@pytest.fixture(scope='module')
def built_runs():
    sc = built_scenario()
    base = {'coiled_at_zero': 62.0, 'path_length': 16.0}
    return {name: run(sc, EstimatorParams.from_mapping({**base, **extra}), known=False)
            for name, extra in (('fixed', FIXED), ('learned', {}), ('stated', STATED))}


def test_without_calibration_the_offsets_bias_the_length_beyond_its_sigma(built_runs):
    # The symptom: with the nominal mast and cable the events disagree by up to 7 mm, the
    # length follows whichever it saw last, and its sigma does not know.
    data, est = built_runs['fixed']
    error = np.abs(data[:, 2] - data[:, 1])
    late = data[:, 4] >= 60.0
    assert np.max(error[late]) > 6e-3
    assert np.mean(error > 3.0 * data[:, 3]) > 0.02


def test_offsets_learned_online_neither_bias_the_length_nor_drop_the_geometry(built_runs):
    data, est = built_runs['learned']
    error = data[:, 2] - data[:, 1]
    late = data[:, 4] >= 60.0          # each mark has passed the sensors about twice
    assert np.max(np.abs(error[late])) <= 5e-3
    assert np.sqrt(np.mean(error ** 2)) <= 1.2e-3
    assert not est.geometry_dropped and est.counters['lost'] == 0
    assert est.counters['sensor_failures'] == 0 and est.state == EstimatorState.TRACKING
    # Until they are known, the sigma says so: the error stays within 3 sigma.
    assert np.mean(np.abs(error) > 3.0 * data[:, 3]) < 0.005
    # What was learned, against the truth, once their common shift (not observable: an
    # error of h or b) is taken out; within 3 sigma.
    cal = est.calibration
    learned = np.array([v for v, _ in cal.sensor_offsets()])
    sigma = np.array([s for _, s in cal.sensor_offsets()])
    truth = np.array(OFFSETS)
    gap = (learned - learned.mean()) - (truth - truth.mean())
    assert np.all(np.abs(gap) < 3.0 * sigma) and np.max(np.abs(gap)) < 1.5e-3
    marks = np.array([v for v, _ in cal.mark_errors()])
    gap = (marks - marks.mean()) - (np.array(MARK_ERRORS) - np.mean(MARK_ERRORS))
    assert np.sqrt(np.mean(gap ** 2)) < 1.2e-3
    assert cal.pairs > 300
    assert math.sqrt(cal.common_variance) < cal.sensor_sigma


def test_tolerances_stated_exact_but_wrong_are_found_and_learned(built_runs):
    # The same mast and cable stated as known exactly: the events contradict it, the
    # estimator says so (naming a sensor and a mark) and learns them with the wider
    # tolerances checked against (4 / 3 mm), instead of publishing the biased length.
    data, est = built_runs['stated']
    cal = est.calibration
    assert cal.enabled and (cal.sensor_sigma, cal.mark_sigma) == (0.004, 0.003)
    assert re.search(r'contradict the stated .* sensor \d .* mark \d+', cal.warning)
    assert est.status()['calibration_warning'] == cal.warning
    error = data[:, 2] - data[:, 1]
    late = data[:, 4] >= 60.0
    assert np.max(np.abs(error[late])) <= 5e-3
    # Until the events contradict the statement, the sigma follows it (1 % of the samples
    # beyond 3 sigma over the whole run); once learned, it knows what is unknown.
    assert np.mean(np.abs(error[late]) > 3.0 * data[late, 3]) < 0.005


def pairs(cal: Calibration, offsets: list[float], errors: list[float], count: int,
          seed: int = 1) -> None:
    """Events in a row, the sensors and marks of paper29 passing at 0.1 m/rad, each moved by
    its sensor's offset and its mark's error plus 2 mm of noise."""
    rng = np.random.default_rng(seed)
    theta = 0.0
    for i in range(count):
        sensor, mark = 1 + i % 6, 1 + (i * 7) % 29
        rho = 2.0 * (29 - mark) + 2.4 * (sensor - 1)
        seen = rho + offsets[sensor - 1] + errors[mark - 1] + rng.normal(0.0, 0.002)
        theta = seen / 0.1
        cal.observe(mark, sensor, rho, theta, 0.1, 0.0, 0.3 * i, ('layer',), 0.0)
        cal.forget_last() if i % 5 == 4 else None


def test_the_tolerance_check_on_pairs():
    levers = [2.0 * (29 - m) + 0.6 for m in range(1, 30)]
    exact = Calibration(6, 29, 0.0, 0.0, 0.002, 5.0, levers, (0.004, 0.003), 11.5)
    assert not exact.enabled and exact.wider is not None
    pairs(exact, [0.0] * 6, [0.0] * 29, 3000)
    assert exact.warning == '' and not exact.enabled and exact.evidence < 0.0
    wrong = Calibration(6, 29, 0.0, 0.0, 0.002, 5.0, levers, (0.004, 0.003), 11.5)
    pairs(wrong, OFFSETS, MARK_ERRORS, 300)
    assert wrong.enabled and wrong.wider is None and 'sensor' in wrong.warning
    assert wrong.pairs > 0 and wrong.correction(1, 1) != 0.0
    # stated as wide as the check, or the check off: nothing to check
    assert Calibration(6, 29, 0.004, 0.003, 0.002, 5.0, levers, (0.004, 0.003),
                       11.5).wider is None
    assert Calibration(6, 29, 0.0, 0.0, 0.002, 5.0, levers, (0.004, 0.003)).wider is None


def test_a_stored_calibration_gives_the_same_corrections():
    cal = Calibration(6, 29, 0.002, 0.002, 0.002, 5.0, [float(v) for v in range(29)])
    # two events of mark 10 on sensors 2 and 3, 2.4 m apart by the table, 2.404 m by the drum
    cal.observe(10, 2, 20.0, 0.0, 0.1, 0.0, 0.0, ('layer',), 0.0)
    cal.observe(10, 3, 22.4, 24.04, 0.1, 0.0, 2.4, ('layer',), 0.0)
    assert cal.pairs == 1
    # half of the 4 mm: prior var(o_3 - o_2) = 2 (2 mm)^2 against 2 (2 mm)^2 of event noise
    assert cal.correction(10, 3) - cal.correction(10, 2) == pytest.approx(0.002, rel=1e-9)
    other = Calibration(6, 29, 0.002, 0.002, 0.002, 5.0, [float(v) for v in range(29)])
    other.load(cal.to_dict())
    for mark, sensor in ((10, 2), (10, 3), (1, 6)):
        assert other.correction(mark, sensor) == pytest.approx(cal.correction(mark, sensor))
        assert other.variance(mark, sensor) == pytest.approx(cal.variance(mark, sensor))
    with pytest.raises(ValueError, match='6 sensors and 29 marks'):
        Calibration(5, 29, 0.002, 0.002, 0.002, 5.0, [0.0] * 29).load(cal.to_dict())


def test_unknown_offsets_do_not_delay_the_first_length():
    # Learning is on by default. The offsets' unknown part widens the events' noise only
    # once a length is published: widened while confirming, the strain model took more
    # events to know the length to declare_sigma (the first length 1.3 s later here, 2 s
    # on paper29_60m), and a slow 16 s run never published one.
    sc = scenario(initial_length=30.0, seed=29, sensors={'jitter': 0.002, 'misread': 0.02},
                  trajectory=[{'length': 22.0, 'speed': 0.3}])
    base = {'coiled_at_zero': 62.0, 'path_length': 16.0}
    learned, est = run(sc, EstimatorParams.from_mapping(base), known=False)
    fixed, _ = run(sc, EstimatorParams.from_mapping({**base, **FIXED}), known=False)
    assert est.calibration.enabled and len(fixed) > 0
    assert learned[0, 0] == fixed[0, 0]
    # Published, the sigma knows the offsets are unknown (their common shift at least), and
    # the trend of the print errors along the cable, held at zero while learning.
    cal = est.calibration
    scale = np.array([cal.scale_variance(length) for length in learned[:, 2]])
    assert np.all(learned[:, 3] ** 2 >= cal.common_variance + scale)
    # 29 marks 2 m apart, 1.5 mm each: the trend's slope is known to 1.5 mm / 90.1 m; the
    # sensors' mean depth 6.6 m below the exit, the levers' mean 40.6 m
    assert math.sqrt(cal.scale_variance(14.0)) == pytest.approx(
        0.0015 / math.sqrt(8120.0) * abs(14.0 + 6.6 - 40.6), rel=1e-6)
