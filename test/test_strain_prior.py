"""The estimator follows a predicted strain between events (core/tracking/strain_prior)."""
from collections import deque

from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorState, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from cable_vernier.core.tracking.strain_prior import StrainPrior
import numpy as np
import pytest

CONFIG = load_config('paper29')


def run(prior_error: float | None, lag: float = 0.02, seed: int = 4):
    """Errors of the published length on a cable whose strain follows the load; the prior
    (when not None) is the true strain times (1 + prior_error), ``lag`` s late."""
    sc = SimScenario.from_mapping({
        'initial_length': 20.0, 'rate': 100.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0, 'radius_error': 0.004},
        'sensors': {'jitter': 0.002},
        'strain': {'static': 0.0004, 'amplitude': 0.0003, 'period': 20.0},
        'trajectory': [{'length': 30.0, 'speed': 0.4}, {'length': 18.0, 'speed': 0.4},
                       {'length': 28.0, 'speed': 0.4}]}, CONFIG)
    est = LengthEstimator(CONFIG, __import__('cable_vernier.core.estimator', fromlist=[
        'EstimatorParams']).EstimatorParams(coiled_at_zero=62.0, path_length=16.0))
    late = deque()
    errors = []
    for s in WinchSimulator(CONFIG, sc, seed=seed).run():
        if prior_error is not None:
            late.append((s.stamp, s.strain))
            while late and late[0][0] <= s.stamp - lag:
                t, e = late.popleft()
                est.set_strain_prior(t, e * (1 + prior_error), abs(e) * 0.1)
        sample = est.on_encoder(s.stamp, s.angle)
        if not errors and sample is None and est.state != EstimatorState.TRACKING:
            est.set_length(s.true_length, 0.001)
        est.on_colours(s.stamp, s.rgb)
        if sample is not None:
            errors.append(sample.length - s.true_length)
    return np.abs(np.array(errors[len(errors) // 4:]))


def test_a_good_prior_cuts_the_error_between_events():
    without = run(None)
    with_prior = run(0.0)
    wrong_stiffness = run(0.1)      # EA 10 % off
    print('max without, with, 10 % off:', without.max(), with_prior.max(),
          wrong_stiffness.max())
    assert with_prior.max() < 0.7 * without.max()
    assert wrong_stiffness.max() < without.max()


def test_prior_series_interpolates_holds_and_refuses():
    prior = StrainPrior(path_length=10.0)
    assert prior.add(1.0, 1e-4, 1e-5) and prior.add(2.0, 3e-4, 1e-5)
    assert not prior.add(1.5, 2e-4, 1e-5)             # not after the last
    assert not prior.add(3.0, float('nan'), 1e-5)
    assert prior.at(1.5) == pytest.approx(2e-4) and prior.at(9.0) == 3e-4
    assert prior.stretch(1.0, 20.0) == 0.0             # the reference starts here
    assert prior.stretch(2.0, 20.0) == pytest.approx(2e-4 * 30.0)


def test_nominal_strain_stands_for_the_prediction_until_one_comes():
    prior = StrainPrior(path_length=10.0, nominal=2e-4, nominal_sigma=4e-5)
    assert prior.active and prior.at(5.0) == 2e-4 and prior.sigma == 4e-5
    assert prior.stretch(1.0, 20.0) == 0.0 and prior.stretch(3.0, 20.0) == 0.0
    # the first prediction is a better value of the same strain, not a stretch
    assert prior.add(4.0, 3e-4, 1e-5)
    assert prior.stretch(4.5, 20.0) == 0.0
    assert prior.add(5.0, 3.5e-4, 1e-5)                # its changes are
    assert prior.stretch(5.0, 20.0) == pytest.approx(0.5e-4 * 30.0)
    assert not StrainPrior(path_length=10.0, nominal=2e-4).active     # sigma 0: off


def identified_errors(nominal: float | None, seed: int = 3):
    """A cable under a static strain of 4e-4, identified by the estimator; the published
    length's errors, with ``nominal`` (sigma 20 %) as estimator.strain_nominal or none."""
    from cable_vernier.core.estimator import EstimatorParams
    sc = SimScenario.from_mapping({
        'initial_length': 20.0, 'rate': 100.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0, 'radius_error': 0.004},
        'sensors': {'jitter': 0.002}, 'strain': {'static': 0.0004},
        'trajectory': [{'length': 30.0, 'speed': 0.4}, {'length': 22.0, 'speed': 0.4}]},
        CONFIG)
    extra = {} if nominal is None else {'strain_nominal': nominal,
                                        'strain_nominal_sigma': 0.2 * nominal}
    est = LengthEstimator(CONFIG, EstimatorParams(coiled_at_zero=62.0, path_length=16.0,
                                                  **extra))
    errors = []
    for s in WinchSimulator(CONFIG, sc, seed=seed).run():
        sample = est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
        if sample is not None:
            errors.append(sample.length - s.true_length)
    return np.abs(np.array(errors))


def test_a_nominal_strain_keeps_a_static_strain_out_of_the_first_lengths():
    """Before any prediction the strain-free model takes the strain's e L for the length
    (L from mark to mark); the strain track seeded from the nominal does not."""
    without = identified_errors(None)
    nominal = identified_errors(0.00044)     # 10 % off
    print('max without, with a nominal 10 % off:', without.max(), nominal.max())
    assert without.size and nominal.size
    assert nominal.max() < 0.7 * without.max()
