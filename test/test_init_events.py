"""The identification's events fitted again once the length is known
(core/tracking/init_events.py): the radius over the identification's travel."""
from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator

CONFIG = load_config('paper29')


def first_tracking(refit: int, seed: int, nominal: bool = True):
    """(radius error at the first published length, max length error over the next 1.5 m)
    on a drum 0.4 % larger than configured, coiling then paying out fast, under a static
    strain of 2e-4 (known to 20 % as estimator.strain_nominal when ``nominal``)."""
    sc = SimScenario.from_mapping({
        'initial_length': 20.0, 'rate': 100.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0, 'radius_error': 0.004},
        'sensors': {'jitter': 0.002, 'miss': 0.02}, 'strain': {'static': 0.0002},
        'trajectory': [{'length': 14.0, 'speed': 0.4}, {'length': 19.0, 'speed': 1.2}]},
        CONFIG)
    sim = WinchSimulator(CONFIG, sc, seed=seed)
    known = {'strain_nominal': 0.00022, 'strain_nominal_sigma': 0.000044} if nominal else {}
    est = LengthEstimator(CONFIG, EstimatorParams(coiled_at_zero=62.0, path_length=16.0,
                                                  init_refit_events=refit, **known))
    r_error, start, errors, lengths = None, None, [], []
    for s in sim.run():
        sample = est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
        if sample is None:
            continue
        if r_error is None:
            true_r = sim.drum.radius(sim.layer_at(sim.phi0 - sim.theta))
            r_error, start = est.radius / true_r - 1.0, s.true_length
        if abs(s.true_length - start) <= 1.5:
            errors.append(abs(sample.length - s.true_length))
        lengths.append(sample.length)
    return r_error, max(errors), lengths


def test_the_radius_is_known_from_the_identification_events():
    plain = [first_tracking(0, seed)[:2] for seed in (1, 2, 3)]
    refit = [first_tracking(64, seed)[:2] for seed in (1, 2, 3)]
    print('radius error, max error without:', plain, 'with:', refit)
    assert max(abs(r) for r, _ in refit) < 0.5 * max(abs(r) for r, _ in plain)
    assert max(m for _, m in refit) < max(m for _, m in plain)


def test_no_refit_while_the_strain_is_unknown():
    """Without a known strain the events cannot tell a radius from e L: nothing changes."""
    assert first_tracking(64, 2, nominal=False) == first_tracking(0, 2, nominal=False)
