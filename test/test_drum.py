"""The drum model (issue 13): the radius convention in the configuration, the simulator's
drum physics, and the layer changes on the drum scenarios of config/scenarios/.

Each test pins one symptom of the issue; on the code before the drum model they fail as
noted (figures from ``bench/bench_tracking.py`` and these tests run on that code)."""
from dataclasses import replace
import json
import math

import numpy as np
import pytest

from cable_vernier.commands.benchmark import estimator_params, run_benchmark
from cable_vernier.config_file import load_config, load_scenario
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator

CONFIG = load_config('paper29')


def paper29(**drum):
    data = {'mast': {'height': 15.0, 'sensor_spacing': 2.4},
            'cable': {'mark_spacing': 2.0, 'sequence': '12312112213222323313111333212'},
            'drum': drum}
    return WinchConfig.from_mapping(data)


# Configuration ---------------------------------------------------------------------------------
def test_a_bare_radius_key_is_refused_as_ambiguous():
    # Before: drum.radius was read as the first layer's axis, whatever the integrator meant.
    with pytest.raises(ConfigError) as info:
        paper29(radius=0.1)
    assert info.value.key == 'drum.radius'
    assert 'first_layer_radius' in str(info.value) and 'bare_radius' in str(info.value)


def test_the_bare_radius_puts_the_first_axis_half_a_diameter_up():
    drum = paper29(bare_radius=0.1, cable_diameter=0.004).drum
    assert drum.radius == pytest.approx(0.102)
    assert paper29(first_layer_radius=0.1).drum.radius == 0.1
    # Plain-drum defaults: a layer adds d and holds width / d turns.
    assert drum.layer_pitch == 0.004 and drum.turns_per_layer == pytest.approx(50.0)


@pytest.mark.parametrize('drum, key', [
    ({'bare_radius': 0.1}, 'drum.cable_diameter'),        # the pair is required
    ({'bare_radius': 0.1, 'first_layer_radius': 0.1, 'cable_diameter': 0.004},
     'drum.bare_radius'),
    ({'counts_per_rev': 4096}, 'drum.first_layer_radius'),     # no radius at all
    ({'first_layer_radius': 0.001, 'cable_diameter': 0.004}, 'drum.first_layer_radius'),
    ({'first_layer_radius': 0.1, 'layer_pitch': 0.003}, 'drum.layer_pitch'),   # < sqrt(3)/2 d
    ({'first_layer_radius': 0.1, 'layer_pitch': 0.006}, 'drum.layer_pitch'),
    ({'first_layer_radius': 0.1, 'turns_per_layer': 52}, 'drum.turns_per_layer'),
    ({'first_layer_radius': 0.1, 'turns_per_layer': 0.5}, 'drum.turns_per_layer'),
])
def test_an_impossible_drum_is_a_clear_error(drum, key):
    with pytest.raises(ConfigError) as info:
        paper29(**drum)
    assert info.value.key == key, str(info.value)


# Simulator -------------------------------------------------------------------------------------
def test_the_simulated_drum_has_its_own_radius_convention_and_nested_layers():
    # Before: the scenario key drum.bare_radius did not exist (ConfigError).
    sc = SimScenario.from_mapping({'drum': {'bare_radius': 0.1, 'layer_pitch': 0.00348,
                                            'turns_per_layer': 48.6, 'crossover': 0.5,
                                            'coiled_at_zero': 80.0}}, CONFIG)
    sim = WinchSimulator(CONFIG, sc)
    assert sim.drum.radius(0) == pytest.approx(0.102)
    assert sim.drum.radius(2) - sim.drum.radius(1) == pytest.approx(0.00348)
    # Layer 0 ends after 48.6 turns (not 48, not 49): 2 pi 48.6 r0 of cable.
    assert sim.coiled(2 * math.pi * 48.6) == pytest.approx(2 * math.pi * 48.6 * 0.102)
    assert sim.layer_at(2 * math.pi * 48.59) == 0 and sim.layer_at(2 * math.pi * 48.61) == 1
    # Within the crossover (half a turn) the radius climbs: dcoiled/dphi between the two.
    phi = 2 * math.pi * (48.6 + 0.25)
    slope = (sim.coiled(phi + 1e-4) - sim.coiled(phi - 1e-4)) / 2e-4
    assert 0.102 < slope < 0.102 + 0.00348


# Layer changes on the drum scenarios -----------------------------------------------------------
def run(name, learned=False, legs=None, seed=None):
    sc = load_scenario(name)
    if legs is not None:
        sc = replace(sc, trajectory=tuple(sc.trajectory[i] for i in legs))
    if seed is not None:
        sc = replace(sc, seed=seed)
    config = load_config(sc.config)
    p = estimator_params(sc)
    if learned:
        p = replace(p, coiled_at_zero=None)
    return run_benchmark(sc, config, p)


def test_a_learned_layer_change_is_sharp_every_time_it_is_crossed_again():
    # Before: each re-crossing of the learned change cost 14-19 mm again (15.5, 18.7 here).
    result = run('drum_recross', learned=True, legs=range(5))
    rows = result['crossings']
    assert [r['first'] for r in rows] == [True, False, False, False]
    assert {r['direction'] for r in rows} == {'coiling', 'paying out'}
    assert max(r['max'] for r in rows[1:]) < 0.005, rows
    assert result['lost'] == 0


def test_drum_content_given_with_the_bare_radius_taken_for_the_axis():
    # Before: the geometry was dropped ("events from sensors [1, 6] show a layer change ...
    # far from every predicted one") and the error reached 41 mm.
    # The target is 5 mm everywhere; the first crossing (a change never seen, the
    # content given to 0.1 m) reaches 4.0-6.6 mm over 5 seeds (bench/bench_tracking.py).
    result = run('drum_bare_radius', legs=[0, 1, 2, 3, 9, 10])
    assert result['vernier']['max'] < 0.008, result['crossings']
    assert result['lost'] == 0
    assert all(r['max'] < 0.005 for r in result['crossings'] if not r['first'])


def test_nested_layers_are_learned_at_their_first_crossing():
    # Before: the geometry was dropped, the length lost 4 times, 52 mm on re-crossings.
    result = run('drum_nested', legs=[0, 1, 2, 3, 9, 10, 11])
    rows = result['crossings']
    assert result['lost'] == 0 and result['tracked_fraction'] == 1.0
    # (the 5 mm target: 5.3 mm on this shortened run, bench/bench_tracking.py has
    # the full runs)
    assert max(r['max'] for r in rows if not r['first']) < 0.006, rows
    assert sum(r['first'] for r in rows) == 2


def test_learned_layer_changes_survive_a_restart():
    # What the layer model learned goes to the state file (as JSON) and back: after a
    # restart the next crossing is a re-crossing, not a first one (~15 mm).
    full = load_scenario('drum_recross')
    sc = replace(full, trajectory=full.trajectory[:3])
    p = replace(estimator_params(sc), coiled_at_zero=None)
    sim = WinchSimulator(CONFIG, sc, seed=sc.seed)
    est = LengthEstimator(CONFIG, p)
    for s in sim.run():
        est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
    assert est.layers.fit.changes, 'the change was not kept'
    state = json.loads(json.dumps(est.layers.export()))
    # A new estimator: restored, the length set by hand, across the change again.
    sc2 = replace(sc, trajectory=full.trajectory[3:5], initial_length=sim.rho)
    sim2 = WinchSimulator(CONFIG, sc2, seed=sc.seed + 1)
    restored = LengthEstimator(CONFIG, p)
    assert restored.layers.restore(state)
    # (to 1 cm within reach: radius observations since the last refit move them a little)
    near = [b for b in est.layers.bounds if b < 100.0]
    assert restored.layers.bounds[-len(near):] == pytest.approx(near, abs=0.01)
    errors = []
    for i, s in enumerate(sim2.run()):
        sample = restored.on_encoder(s.stamp, s.angle)
        if i == 0:
            restored.set_length(s.true_length, 0.001)
        restored.on_colours(s.stamp, s.rgb)
        if sample is not None:
            errors.append(sample.length - s.true_length)
    assert np.max(np.abs(errors)) < 0.005
    # A state from another drum is refused.
    other = LengthEstimator(load_config('paper40'), p)
    assert not other.layers.restore(dict(state, drum=[0.2, 0.004, 50.0, 0.004]))


# Fixed symptoms (bench/bench_tracking.py --seeds 3 before and after) -------------------------
def nested_truth(index):
    """A change of drum_nested.yaml's drum (what the simulator builds), by the model's
    formula."""
    from cable_vernier.core.tracking.drum_model import DrumFit
    true = DrumFit(80.0, 1.0, 0.1, 1.0, 0.00348, 1.0, 48.6, 1.0, crossover=0.5)
    return true.bound_of(true.x, index)


def test_nested_layers_make_the_turns_per_layer_uncertain():
    # Two layers' radii show a pitch 0.87 d: the drum is not the plain one configured, and
    # its turns per layer are not width / d to a quarter turn. Before: change 1 predicted
    # 1.0 m off at 0.15 m sigma (6.8 sigma), its first crossing cost 26-28 mm.
    layers = LengthEstimator(CONFIG, estimator_params(load_scenario('drum_nested'))).layers
    layers.fit.observe_radius(0, 0.1, 1e-9)
    layers.fit.observe_radius(1, 0.10348, 1e-9)
    layers.fit.observe_change(0, nested_truth(0), 0.02 ** 2)
    layers._predict()
    sigma = math.sqrt(layers.bound_var[1])
    assert abs(layers.bounds[1] - nested_truth(1)) < 2.0 * sigma
    # A plain drum measured plain keeps its tight prior.
    plain = LengthEstimator(CONFIG, estimator_params(load_scenario('drum_recross'))).layers
    plain.fit.observe_radius(0, 0.1, 1e-9)
    plain.fit.observe_radius(1, 0.104, 1e-9)
    plain._predict()
    assert plain.fit.sigma0[3] == 0.25


@pytest.mark.parametrize('learned', [False, True])
def test_nested_first_crossing_of_the_second_change(learned):
    # Before: 26.1 mm given, 27.6 mm learned (bound 8.7 mm: the travel to the next event);
    # after: 5-7 mm given, 9.7 mm learned (the blend's radius is a mixture of the two
    # layers' with its variance: at the two layers' own 0.03 mm it stayed at the 1/3 blend
    # while the events showed the full step, 19 mm).
    result = run('drum_nested', learned=learned, legs=[0, 1, 2, 8, 9])
    first = [r for r in result['crossings'] if r['first'] and r['change'] == 1]
    assert first and first[0]['max'] < 0.012, first


def test_a_learned_change_is_taken_on_the_first_event_that_shows_it():
    # Without the drum content: the first event past the change had a residual of -11.6 mm,
    # inside the wide gate, and the radius filter took 0.8 mm of the 4 mm step; 1.1 s without
    # events later the error was 31 mm (bound 8.6 mm). Now the step is taken there: 11.7 mm.
    result = run('drum_recross', learned=True, legs=[0, 1], seed=113)
    first = result['crossings'][0]
    assert first['first'] and first['max'] < 0.015, first


def test_the_layer_next_to_a_certain_one_is_known_to_the_pitch():
    # Content given, first axis d/2 off: the radius of layer 0 right after its first
    # crossing is layer 1's (measured) minus the fitted pitch, +- the pitch's sigma. Before,
    # +- 1 % of the radius let one 2-sigma event pull it 0.7 mm off: 7.8 mm (now 4.2 mm).
    layers = LengthEstimator(CONFIG, estimator_params(load_scenario('drum_bare_radius'))).layers
    layers.learned[1] = (0.106, 1e-10)
    layers.fit.observe_radius(1, 0.106, 1e-10)
    layers._predict()
    r, var = layers.prior(0)
    assert r == pytest.approx(0.102, abs=2e-4)
    assert math.sqrt(var) < 3e-4
    result = run('drum_bare_radius', legs=[0, 1], seed=114)
    assert result['vernier']['max'] < 0.005, result['crossings']


def test_a_change_is_refitted_from_the_events_own_lengths():
    # Just past a change the filtered length lags on the old radius; fitting the sides' lines
    # to it put the change 0.14 m (3 sigma) off, 6.4 mm at the next re-crossing.
    sc = load_scenario('drum_recross')
    sc = replace(sc, trajectory=sc.trajectory[:2])
    est = LengthEstimator(CONFIG, estimator_params(sc))
    sim = WinchSimulator(CONFIG, sc, seed=sc.seed)
    for s in sim.run():
        est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
    used = {round(e.rho, 9) for e in est.new_events if e.accepted}
    assert len(est._accepted) > 6
    assert all(round(rho, 9) in used for _, rho, _ in est._accepted)


def test_a_change_is_met_where_the_events_put_it_not_where_the_track_took_it():
    # The track took the change 0.3 m (3 rad) late: the event just past the true change
    # was counted on the old side and bent its line. Before: the sides as given, the
    # meeting point 31 mm off here (on drum_bare_radius learned, seed 114, a learned change
    # kept 0.17 m off: 5.7 mm at its next crossing); now the events are assigned by the
    # change point that fits them best.
    from cable_vernier.core.tracking.layer_jumps import change_point, intersect
    rng = np.random.default_rng(1)
    theta = np.arange(-30.0, 40.0, 3.8) + 0.3
    rho = (50.0 + np.where(theta < 10.0, 0.106, 0.102) * (theta - 10.0)
           + rng.normal(0.0, 0.002, theta.size))
    events = list(zip(theta.tolist(), rho.tolist()))
    old = [ev for ev in events if ev[0] < 13.0]
    new = [ev for ev in events if ev[0] >= 13.0]
    assert change_point(events, 1.0, 4e-6, 4e-6, 0.106, 0.102, 0.002) == pytest.approx(
        10.0, abs=0.5)
    b, var, r_old, r_new = intersect(old, new, 4e-6, 4e-6, 0.106, 0.102, 0.002)
    assert abs(b - 50.0) < 2.0 * math.sqrt(var) and abs(b - 50.0) < 0.01
    assert r_old == pytest.approx(0.106, abs=2e-4) and r_new == pytest.approx(0.102, abs=2e-4)
    # Paid out the other way (the new layer at smaller angles): the same change.
    b2, _, _, _ = intersect(new, old, 4e-6, 4e-6, 0.102, 0.106, 0.002)
    assert b2 == pytest.approx(b, abs=0.005)


def test_a_learned_change_is_kept_where_it_is_not_where_it_was_taken():
    # drum_bare_radius, layers learned, seed 114: the change was taken 0.5 m late (the two
    # events 0.13 m past it showed 3.5 mm, inside the noise), both counted on the old side,
    # and kept at 48.045 m (true 47.875 m): its first re-crossing cost 5.7 mm (now 2.4 mm).
    result = run('drum_bare_radius', learned=True, legs=[0, 1, 2], seed=114)
    rows = result['crossings']
    assert [r['first'] for r in rows[:2]] == [True, False], rows
    assert rows[1]['max'] < 0.004, rows
