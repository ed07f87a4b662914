"""Length tracking: simulator, colour classification and LengthEstimator (core, no ROS)."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from cable_vernier.config_file import load_config
from cable_vernier.core.colors import ColourClassifier
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import (EstimatorParams, EstimatorState, LengthEstimator,
                                          VernierEvent)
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


# The real drum 1 % larger than the nominal one (the estimator's radius prior is 1 %): over
# the few metres of these runs the encoder alone is off by centimetres, so an accuracy bound
# of millimetres holds only if the events correct the track.
OFF_DRUM = {'coiled_at_zero': 62.0, 'path_length': 16.0, 'radius_error': 0.01}


def encoder_only(sc: SimScenario, seed: int, est_params: EstimatorParams) -> np.ndarray:
    """|error| per sample of the same estimator given the true length at the first sample
    and fed the encoder only (no colour): the baseline an accuracy test must beat."""
    est = LengthEstimator(CONFIG, est_params)
    errors = []
    for i, s in enumerate(WinchSimulator(CONFIG, sc, seed=seed).run()):
        sample = est.on_encoder(s.stamp, s.angle)
        if i == 0:
            est.set_length(s.true_length, 0.001)
        elif sample is not None:
            errors.append(abs(sample.length - s.true_length))
    assert len(errors) > 100
    return np.array(errors)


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
    sc = scenario(drum=OFF_DRUM)
    data = drive(WinchSimulator(CONFIG, sc, seed=1), LengthEstimator(CONFIG, params(sc)))
    error = data[:, 2] - data[:, 1]
    assert len(data) > 1000
    assert np.max(np.abs(error)) < 0.01
    assert np.sqrt(np.mean(error ** 2)) < 0.004
    # On the same data the encoder alone is off by 4 cm at the end (1 % of 4 m).
    alone = encoder_only(sc, 1, params(sc))
    assert np.max(alone) > 0.03 and np.sqrt(np.mean(alone ** 2)) > 0.015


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


# State transitions ----------------------------------------------------------------------------
def test_every_state_transition_with_its_reason():
    sc = scenario(initial_length=25.0, sensors={'jitter': 0.001},
                  trajectory=[{'length': 19.0, 'speed': 0.5}])
    sim = WinchSimulator(CONFIG, sc, seed=2)
    est = LengthEstimator(CONFIG, params(sc))
    assert est.state == EstimatorState.UNINITIALIZED and est.length is None
    states = []
    last = None
    for s in sim.run():
        sample = est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
        states.append(est.state)
        if sample is not None:
            last = (s, sample)
    assert states[0] == EstimatorState.INITIALIZING
    assert EstimatorState.TRACKING in states
    s, sample = last
    assert abs(sample.length - s.true_length) < 0.01
    # An encoder jump: lost, then the next events identify the length again.
    jump = s.angle + 40.0
    assert est.on_encoder(s.stamp + 0.005, jump) is None
    assert est.state == EstimatorState.LOST
    assert est.length is None and est.counters['encoder_jumps'] == 1
    sc2 = scenario(initial_length=s.true_length, sensors={'jitter': 0.001},
                   trajectory=[{'length': s.true_length - 6.0, 'speed': 0.5}])
    sim2 = WinchSimulator(CONFIG, sc2, seed=5)
    t0 = s.stamp + 0.005
    after = []
    for s2 in sim2.run():
        sample = est.on_encoder(t0 + s2.stamp, s2.angle + jump)
        est.on_colours(t0 + s2.stamp, s2.rgb)
        after.append(est.state)
        if sample is not None:
            final = (s2, sample)
    assert after[0] == EstimatorState.LOST
    assert EstimatorState.INITIALIZING in after
    assert after[-1] == EstimatorState.TRACKING
    s2, sample = final
    assert abs(sample.length - s2.true_length) < 0.01
    reasons = [(old, new) for _, old, new, reason in est.transitions if reason]
    assert reasons[:5] == [('uninitialized', 'initializing'), ('initializing', 'tracking'),
                           ('tracking', 'lost'), ('lost', 'initializing'),
                           ('initializing', 'tracking')]
    assert 'encoder jump' in est.transitions[2][3]


def test_a_run_of_inconsistent_events_loses_the_length():
    sc = scenario(initial_length=20.0, trajectory=[{'length': 26.0, 'speed': 0.5}])
    sim = WinchSimulator(CONFIG, sc, seed=1)
    est = LengthEstimator(CONFIG, params(sc))
    first = True
    for s in sim.run():
        est.on_encoder(s.stamp, s.angle)
        if first:
            # A wrong manual length (0.7 m off): no event fits, the estimator must give up
            # rather than track it.
            est.set_length(s.true_length + 0.7, 0.001)
            first = False
        est.on_colours(s.stamp, s.rgb)
        if est.state != EstimatorState.TRACKING:
            break
    assert est.state == EstimatorState.LOST
    assert 'inconsistent events' in est.transitions[-1][3]
    assert est.counters['events_used'] == 0
    assert est.counters['events_rejected'] >= est.params.lost_after


# Radius and layers ----------------------------------------------------------------------------
def test_radius_is_tracked_per_layer_across_a_layer_change():
    # 62 m on the drum at rho 0: layer 0 holds ~31.4 m, so the layer changes near 30.6 m.
    sc = scenario(initial_length=36.0, drum={'coiled_at_zero': 62.0, 'path_length': 16.0,
                                             'radius_error': 0.003, 'layer_pitch': 0.0035,
                                             'turns_per_layer': 49.6},
                  sensors={'jitter': 0.002, 'miss': 0.02},
                  trajectory=[{'length': 24.0, 'speed': 0.8}, {'length': 37.0, 'speed': 0.8},
                              {'length': 24.0, 'speed': 0.8}])
    sim = WinchSimulator(CONFIG, sc, seed=3)
    # The integrator knows the cable on the drum to half a metre only.
    est = LengthEstimator(CONFIG, EstimatorParams(coiled_at_zero=62.5, path_length=16.0))
    radii = {}
    first = True
    errors = []
    for s in sim.run():
        sample = est.on_encoder(s.stamp, s.angle)
        if first:
            est.set_length(s.true_length, 0.001)
            first = False
        est.on_colours(s.stamp, s.rgb)
        if sample is not None:
            errors.append((s.layer, sample.length - s.true_length))
            if est.radius is not None:
                radii.setdefault(s.layer, []).append(est.radius)
    true0 = sim.drum.radius(0)
    true1 = sim.drum.radius(1)
    assert set(radii) == {0, 1}
    model = est.layer_model()
    # Each layer's learned radius within 0.1 % of the truth: not one global mean (the two
    # differ by 3.5 %), and not the nominal geometry (0.3 % and 0.5 mm pitch off).
    assert model['radii'][0] == pytest.approx(true0, rel=1e-3)
    assert model['radii'][1] == pytest.approx(true1, rel=1e-3)
    error = np.array([e for _, e in errors])
    assert np.max(np.abs(error)) < 0.015
    assert np.sqrt(np.mean(error ** 2)) < 0.003
    # The change was crossed three times: its position was learned. Truth: 62 m minus
    # 49.6 turns and half the crossover (where a sharp change holds the same cable); the
    # nominal prediction (62.5 m minus 50 turns) is over 0.2 m off.
    true_bound = sc.drum.coiled_at_zero - sim.coiled(2 * math.pi * (49.6 + sc.drum.crossover / 2))
    nominal_bound = est.layers.nominal[0]
    assert abs(nominal_bound - true_bound) > 0.2
    assert abs(model['bounds'][0] - true_bound) < 0.1
    assert model['bound_sigma'][0] < est.params.boundary_sigma / 3


# Misreads, reversals, failures ------------------------------------------------------------------
def test_a_misread_colour_is_rejected_and_counted():
    sc = scenario(initial_length=20.0, drum=OFF_DRUM,
                  trajectory=[{'length': 23.0, 'speed': 0.5}])
    sim = WinchSimulator(CONFIG, sc, seed=4)
    est = LengthEstimator(CONFIG, params(sc))
    green = np.array(CONFIG.colour(2).rgb, dtype=np.uint8)
    blue = np.array(CONFIG.colour(3).rgb, dtype=np.uint8)
    red = np.array(CONFIG.colour(1).rgb, dtype=np.uint8)
    first = True
    pulses = 0
    was_on = False
    forged = None
    events = []
    for s in sim.run():
        est.on_encoder(s.stamp, s.angle)
        if first:
            est.set_length(s.true_length, 0.001)
            first = False
        rgb = s.rgb.copy()
        on = rgb[2].max() > 120            # sensor 3 sees a mark
        if on and not was_on:
            pulses += 1
        was_on = on
        if on and pulses == 2:
            # The second mark sensor 3 sees is reported in another palette colour.
            shown = int(np.argmax([np.abs(rgb[2].astype(int) - c.astype(int)).sum() * -1
                                   for c in (red, green, blue)])) + 1
            forged = 1 + shown % 3
            rgb[2] = (red, green, blue)[forged - 1]
        est.on_colours(s.stamp, rgb)
        events += est.pop_events()
    assert forged is not None
    rejected = [e for e in events if not e.accepted]
    assert len(rejected) == 1
    assert rejected[0].sensor == 3 and rejected[0].colour == forged
    assert 'gate' in rejected[0].reason
    assert est.counters['events_rejected'] == 1
    assert est.state == EstimatorState.TRACKING
    assert sum(e.accepted for e in events) == est.counters['events_used'] > 5
    assert abs(est.length - sim.rho) < 0.005
    assert encoder_only(sc, 4, params(sc))[-1] > 0.02      # 1 % of 3 m


def first_event(offset: float, sigma: float, **overrides) -> tuple[VernierEvent, float]:
    """The first event after set_length(truth + offset, sigma): its residual is -offset
    (the drum is the nominal one, the sensors nearly exact); and the length's sigma then."""
    sc = scenario(initial_length=20.2, rate=1000.0, sensors={'jitter': 0.0002},
                  trajectory=[{'length': 21.2, 'speed': 0.3}])   # events at 20.0, 20.4...
    est = LengthEstimator(CONFIG, params(sc, **overrides))
    for i, s in enumerate(WinchSimulator(CONFIG, sc, seed=13).run()):
        est.on_encoder(s.stamp, s.angle)
        if i == 0:
            est.set_length(s.true_length + offset, sigma)
        before = est.sigma
        est.on_colours(s.stamp, s.rgb)
        events = est.pop_events()
        if events:
            return events[0], before
    raise AssertionError('no event')


@pytest.mark.parametrize('sigma, overrides, gate', [
    (0.001, {'gate_min': 0.05}, None),       # gate_min: the length is better known
    (0.03, {}, None),                        # gate_sigmas x the residual's sigma
    (0.3, {}, 0.3 * 2.0),                    # gate_max_fraction x dc: never wider
], ids=['gate_min', 'sigmas', 'gate_max'])
def test_an_event_just_inside_its_gate_is_used_and_just_outside_rejected(
        sigma, overrides, gate):
    p = params(scenario(), **overrides)
    if gate is None:
        # The residual's variance: the length's at the event plus the event's own.
        _, at = first_event(0.0, sigma, **overrides)
        gate = max(p.gate_min, p.gate_sigmas * math.hypot(at, p.event_sigma))
    for offset in (0.85 * gate, -0.85 * gate):
        event, _ = first_event(offset, sigma, **overrides)
        assert event.accepted and event.reason == 'used', (offset, event)
        assert event.residual == pytest.approx(-offset, abs=0.002)
    for offset in (1.15 * gate, -1.15 * gate):
        event, _ = first_event(offset, sigma, **overrides)
        assert not event.accepted, (offset, event)
        shown = float(re.search(r'gate ([0-9.]+) m', event.reason).group(1))
        assert shown == pytest.approx(gate, rel=0.02), event.reason
        assert event.residual == pytest.approx(-offset, abs=0.002)


def test_direction_reversals_between_two_events_and_inside_a_mark():
    # Back and forth by less than the 0.4 m between events, then a stop and a reversal with
    # the centre of a mark in sensor 1 (rho 22.0 is mark 19 on sensor 1: 10*2); at the
    # mark's edge (21.995) whether the reversal shows depended on the noise drawn.
    sc = scenario(initial_length=20.5, sensors={'jitter': 0.001}, drum=OFF_DRUM,
                  trajectory=[{'length': 20.75, 'speed': 0.3}, {'length': 20.6, 'speed': 0.3},
                              {'length': 20.72, 'speed': 0.3}, {'length': 22.0, 'speed': 0.3},
                              {'wait': 0.5}, {'length': 21.5, 'speed': 0.3},
                              {'length': 23.0, 'speed': 0.5}])
    data = drive(WinchSimulator(CONFIG, sc, seed=6),
                 est := LengthEstimator(CONFIG, params(sc)))
    error = data[:, 2] - data[:, 1]
    assert np.max(np.abs(error)) < 0.006
    assert np.max(encoder_only(sc, 6, params(sc))) > 0.02    # 1 % of 2.5 m
    assert est.counters['events_rejected'] == 0
    # The pulse of the mark the drum turned back inside is not used as an event.
    assert est.counters['pulses_discarded'] >= 1
    assert est.state == EstimatorState.TRACKING


def test_dead_and_stuck_sensors_are_flagged_ignored_and_recovered():
    sc = scenario(initial_length=15.0, sensors={'jitter': 0.001}, drum=OFF_DRUM,
                  failures=[{'sensor': 2, 'mode': 'dead', 'start': 0.0, 'end': 12.0},
                            {'sensor': 4, 'mode': 'stuck', 'start': 6.0, 'end': 9.0,
                             'colour': 2}],
                  trajectory=[{'length': 24.0, 'speed': 0.6}, {'length': 16.0, 'speed': 0.6}])
    sim = WinchSimulator(CONFIG, sc, seed=7)
    est = LengthEstimator(CONFIG, params(sc))
    health = []
    first = True
    worst = 0.0
    for s in sim.run():
        sample = est.on_encoder(s.stamp, s.angle)
        if first:
            est.set_length(s.true_length, 0.001)
            first = False
        est.on_colours(s.stamp, s.rgb)
        health.append((s.stamp, est.sensor_health()))
        if sample is not None:
            worst = max(worst, abs(sample.length - s.true_length))

    def flagged(sensor: int, value: str) -> list[float]:
        return [stamp for stamp, h in health if h[sensor - 1] == value]

    # Sensor 2 is silent from the start: flagged once it missed three of its marks (every
    # dc = 2 m of cable, 0.6 m/s), ignored, then back after it works again at 12 s.
    dead = flagged(2, 'dead')
    assert dead and dead[0] < 12.0 and 12.0 < dead[-1] < 16.0
    stuck = flagged(4, 'stuck')
    assert stuck and 6.0 < stuck[0] < 9.0 and stuck[-1] > 9.0
    assert not flagged(1, 'dead') and not flagged(3, 'stuck')
    assert health[-1][1] == ['ok'] * 6           # both came back with consistent events
    assert est.state == EstimatorState.TRACKING
    assert worst < 0.01
    assert np.max(encoder_only(sc, 7, params(sc))) > 0.05    # 1 % of 9 m
    assert est.counters['sensor_failures'] == 2


# Time alignment -------------------------------------------------------------------------------
def record(sc: SimScenario, seed: int):
    sim = WinchSimulator(CONFIG, sc, seed=seed)
    return [(s.stamp, s.angle, s.rgb, s.true_length) for s in sim.run()]


def test_colour_readings_are_aligned_by_stamp_not_arrival_order():
    sc = scenario(initial_length=20.0, drum=OFF_DRUM,
                  trajectory=[{'length': 24.0, 'speed': 0.8}])
    samples = record(sc, seed=8)
    outcomes = []
    for lag in (0, 15, -15):
        est = LengthEstimator(CONFIG, params(sc))
        est.on_encoder(samples[0][0], samples[0][1])
        est.set_length(samples[0][3], 0.001)
        n = len(samples)
        # lag > 0: colour readings arrive 15 samples late; lag < 0: 15 samples early
        # (before the encoder samples that bracket them). Stamps are the true ones.
        delivered = 0
        for i in range(1, n + abs(lag)):
            if i < n:
                est.on_encoder(samples[i][0], samples[i][1])
            while delivered < n - 1 and delivered + 1 <= i - lag:
                delivered += 1
                est.on_colours(samples[delivered][0], samples[delivered][2])
        events = [(e.sensor, e.mark, e.rho, e.accepted) for e in est.pop_events()]
        outcomes.append((events, est.length))
    assert len(outcomes[0][0]) > 5
    # Every event fits the track it corrects (a 1 % radius error is within its prior).
    assert all(accepted for *_, accepted in outcomes[0][0])
    # The same events, at the same lengths to the micrometre (the learned mast and cable
    # corrections on them are learned with the travel at processing time, which the
    # arrival order moves by a few samples).
    keys = [[(s, m, a) for s, m, _, a in events] for events, _ in outcomes]
    assert keys[1] == keys[0] == keys[2]
    for events, _ in outcomes[1:]:
        assert [r for _, _, r, _ in events] == pytest.approx(
            [r for _, _, r, _ in outcomes[0][0]], abs=1e-6)
    assert outcomes[1][1] == pytest.approx(outcomes[0][1], abs=2e-4)
    assert outcomes[2][1] == pytest.approx(outcomes[0][1], abs=2e-4)
    assert abs(outcomes[0][1] - samples[-1][3]) < 0.005
    assert encoder_only(sc, 8, params(sc))[-1] > 0.03        # 1 % of 4 m


# Strain ---------------------------------------------------------------------------------------
@pytest.mark.parametrize('strain', [0.0, 0.01])
def test_strain_is_estimated_and_compensated_only_when_significant(strain):
    # Starts 1.5 m past the layer change (30.2-30.7 m under 1 % strain): started at 30 m,
    # within the change's uncertainty (0.46 m with the first layer's radius unknown to 1 %)
    # and under a strain not yet known, the length is lost there and found again (issue 13
    # branch; before, a 0.3 m sigma that ignored the radius made the blend start later).
    sc = scenario(initial_length=32.0, strain={'static': strain}, drum=OFF_DRUM,
                  sensors={'jitter': 0.002},
                  trajectory=[{'length': 45.0, 'speed': 0.8}, {'length': 33.0, 'speed': 0.8}])
    sim = WinchSimulator(CONFIG, sc, seed=9)
    est = LengthEstimator(CONFIG, params(sc))
    errors = []
    for s in sim.run():
        sample = est.on_encoder(s.stamp, s.angle)
        if len(errors) == 0 and sample is None and est.state != EstimatorState.TRACKING:
            est.set_length(s.true_length, 0.001)
        est.on_colours(s.stamp, s.rgb)
        if sample is not None:
            errors.append(sample.length - s.true_length)
    assert est.strain == pytest.approx(strain, abs=5e-4)
    assert est.strain_compensated == (strain > 0)
    assert np.sqrt(np.mean(np.square(errors[len(errors) // 2:]))) < 0.004
    alone = encoder_only(sc, 9, params(sc))
    assert np.sqrt(np.mean(np.square(alone[len(alone) // 2:]))) > 0.05


# Scenarios and the benchmark command ---------------------------------------------------------
def test_shipped_scenarios_load_and_a_bad_one_names_the_key(tmp_path):
    from pathlib import Path

    from cable_vernier.config_file import load_scenario
    names = sorted(p.stem for p in (Path(__file__).parent.parent / 'config' / 'scenarios')
                   .glob('paper29_60m*.yaml'))
    assert 'paper29_60m' in names and len(names) >= 4
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name and sc.trajectory
        EstimatorParams.from_mapping(sc.estimator)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('config: paper29\nsensors: {jitter: -1}\n')
    with pytest.raises(ConfigError) as err:
        load_scenario(bad)
    assert 'sensors.jitter' in str(err.value)
    with pytest.raises(ConfigError) as err:
        EstimatorParams.from_mapping({'gate_sigma': 3})
    assert err.value.key == 'estimator.gate_sigma'


def test_benchmark_command_compares_the_three_on_one_run(tmp_path, capsys):
    import json

    from cable_vernier.cli import main
    scenario_file = tmp_path / 'short.yaml'
    scenario_file.write_text(
        'config: paper29\nseed: 3\nrate: 200\ninitial_length: 36.0\n'
        'drum: {radius_error: 0.003, layer_pitch: 0.0035, turns_per_layer: 49.6}\n'
        'sensors: {jitter: 0.002, misread: 0.02, miss: 0.02}\n'
        'trajectory: [{length: 33.0, speed: 0.5}, {length: 26.0, speed: 0.8},'
        ' {length: 34.0, speed: 0.8}]\n'
        'estimator: {coiled_at_zero: 62.3}\n')
    plot = tmp_path / 'errors.png'
    assert main(['benchmark', '--scenario', str(scenario_file), '--json',
                 '--plot', str(plot)]) == 0
    result = json.loads(capsys.readouterr().out)
    for row in ('vernier', 'encoder_nominal', 'encoder_fitted'):
        assert set(result[row]) >= {'rms', 'p99', 'max'}
        assert result[row]['rms'] <= result[row]['p99'] * 1.5 + 1e-9
        assert result[row]['p99'] <= result[row]['max']
    assert result['events_used'] > 10 and result['events_rejected'] >= 0
    # Same data: the estimator beats both encoder-only lengths, and the fitted radius beats
    # the nominal one (it is the least-squares optimum over the same samples).
    assert result['vernier']['rms'] < 0.2 * result['encoder_fitted']['rms']
    assert result['encoder_fitted']['rms'] <= result['encoder_nominal']['rms']
    assert plot.stat().st_size > 10000
    assert main(['benchmark', '--scenario', str(tmp_path / 'missing.yaml')]) == 2


def test_a_mark_appearing_while_the_drum_stands_still_flags_the_sensor_stuck():
    sc = scenario(initial_length=20.0, sensors={'jitter': 0.001},
                  failures=[{'sensor': 3, 'mode': 'stuck', 'start': 3.0, 'end': 3.5,
                             'colour': 1}],
                  trajectory=[{'length': 20.9, 'speed': 0.5}, {'wait': 2.0},
                              {'length': 23.0, 'speed': 0.5}])
    sim = WinchSimulator(CONFIG, sc, seed=11)
    est = LengthEstimator(CONFIG, params(sc))
    first = True
    seen = []
    worst = 0.0
    for s in sim.run():
        sample = est.on_encoder(s.stamp, s.angle)
        if first:
            est.set_length(s.true_length, 0.001)
            first = False
        est.on_colours(s.stamp, s.rgb)
        seen.append((s.stamp, s.true_angle, est.sensor_health()[2]))
        if sample is not None:
            worst = max(worst, abs(sample.length - s.true_length))
    stuck = [(t, a) for t, a, h in seen if h == 'stuck']
    assert stuck, 'never flagged'
    t_stuck, angle = stuck[0]
    still = [a for t, a, _ in seen if 2.9 <= t <= 3.5]
    # Flagged once the colour outlasted a glint (glint_time), the drum still standing.
    glint = EstimatorParams().glint_time
    assert 3.0 + glint <= t_stuck < 3.05 + glint and max(still) - min(still) < 1e-9
    assert seen[-1][2] == 'ok'
    assert est.counters['events_rejected'] == 0
    assert est.counters['pulses_discarded'] >= 1
    assert worst < 0.005 and est.state == EstimatorState.TRACKING


def test_without_drum_geometry_a_layer_change_is_detected_from_the_events():
    # The estimator is told nothing about the layers: the radius jump at the change is found
    # from the first event that no longer fits (a one-diameter step between the last two
    # events explains it), instead of tracking a drifting length or losing it.
    sc = scenario(initial_length=36.0, drum={'coiled_at_zero': 62.0, 'path_length': 16.0},
                  sensors={'jitter': 0.002, 'miss': 0.02, 'misread': 0.02},
                  trajectory=[{'length': 24.0, 'speed': 0.8}, {'length': 37.0, 'speed': 0.8}])
    est = LengthEstimator(CONFIG, EstimatorParams())
    sim = WinchSimulator(CONFIG, sc, seed=3)
    data = drive(sim, est)
    error = np.abs(data[:, 2] - data[:, 1])
    assert est.counters['lost'] == 0 and est.state == EstimatorState.TRACKING
    assert est.counters['layer_changes'] == 2              # down into layer 1 and back
    assert error.max() < 0.04
    assert np.median(error) < 0.003
    assert est.radius == pytest.approx(sim.drum.radius(0), rel=2e-3)


def test_helical_single_layer_drum_and_sigma_growing_between_events():
    sc = scenario(initial_length=20.0, drum={'helical': True, 'helix_pitch': 0.005},
                  trajectory=[{'length': 23.0, 'speed': 0.5}])
    sim = WinchSimulator(CONFIG, sc, seed=12)
    # One radius everywhere: the effective one of the helix.
    assert sim.coiled(20.0) - sim.coiled(10.0) == pytest.approx(
        10.0 * math.hypot(CONFIG.drum.radius, 0.005 / (2 * math.pi)))
    # The mast and the cable known exactly (calibrated): with offsets still unknown an event
    # (2 mm + their ~2.3 mm) may tell less than the 1 mm set by hand (test_calibration).
    est = LengthEstimator(CONFIG, EstimatorParams(sensor_offset_sigma=0.0,
                                                  mark_error_sigma=0.0))
    sigmas = []
    first = True
    used = False
    for s in sim.run():
        sample = est.on_encoder(s.stamp, s.angle)
        if first:
            est.set_length(s.true_length, 0.001)
            first = False
        if sample is not None:
            # 'used': an event was used since the previous sample.
            sigmas.append((used, sample.sigma, abs(sample.length - s.true_length)))
        est.on_colours(s.stamp, s.rgb)
        used = any(e.accepted for e in est.pop_events())
    # Between two events the uncertainty grows with the drum angle; an event shrinks it.
    grows = [b[1] >= a[1] for a, b in zip(sigmas, sigmas[1:]) if not b[0]]
    assert np.mean(grows) > 0.99
    shrinks = [b[1] < a[1] for a, b in zip(sigmas, sigmas[1:]) if b[0]]
    assert shrinks and np.mean(shrinks) > 0.9
    assert max(e for _, _, e in sigmas) < 0.01


def test_an_identified_length_is_published_only_once_confirmed():
    sc = scenario(initial_length=25.0, sensors={'jitter': 0.001},
                  trajectory=[{'length': 17.0, 'speed': 0.5}])
    sim = WinchSimulator(CONFIG, sc, seed=2)
    est = LengthEstimator(CONFIG, params(sc))
    jumped = False
    published_while_confirming = 0
    offset = 0.0
    for s in sim.run():
        sample = est.on_encoder(s.stamp, s.angle + offset)
        est.on_colours(s.stamp, s.rgb)
        if est.confirming:
            published_while_confirming += sample is not None
            assert est.length is None and est.state == EstimatorState.INITIALIZING
            if not jumped:
                # The drum coupling slips while the identification waits for its
                # confirmation: that identification must not be published.
                jumped = True
                offset = 30.0
    assert jumped and published_while_confirming == 0
    reasons = [reason for _, _, _, reason in est.transitions]
    assert any('not confirmed: encoder jump' in r for r in reasons)
    assert est.state == EstimatorState.TRACKING
    assert abs(est.length - sim.rho) < 0.005
    assert 'confirmed by 2 events' in est.transitions[-1][3]


def test_a_length_set_before_the_first_encoder_sample_holds_at_that_sample():
    est = LengthEstimator(CONFIG)
    est.set_length(20.0, 0.001)
    assert est.state == EstimatorState.TRACKING and est.length is None
    sample = est.on_encoder(100.0, 1234.5)        # an incremental encoder far from 0
    assert sample.length == pytest.approx(20.0)
    sample = est.on_encoder(100.01, 1234.6)
    assert sample.length == pytest.approx(20.0 + 0.1 * est.radius, rel=1e-3)
