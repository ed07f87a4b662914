"""A predicted length (the robot monitor's kinematic prior) speeds the identification up,
and a wrong one never becomes a published length (the warm-start path)."""
from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator
import pytest

CONFIG = load_config('paper29')
DC = float(CONFIG.cable.mark_spacing)


def identify(prior_offset, seed, sigma=0.003):
    """Coil at 0.4 m/s from 25 m; (cable travel until the first published length, its
    error) with a prior of the true length + ``prior_offset`` given at the start."""
    sc = SimScenario.from_mapping({
        'initial_length': 25.0, 'rate': 100.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0, 'radius_error': 0.003},
        'sensors': {'jitter': 0.002, 'miss': 0.02},
        'trajectory': [{'length': 5.0, 'speed': 0.4}]}, CONFIG)
    est = LengthEstimator(CONFIG, EstimatorParams(coiled_at_zero=62.0, path_length=16.0,
                                                  prior_track_sigma=0.01))
    start = None
    for s in WinchSimulator(CONFIG, sc, seed=seed).run():
        sample = est.on_encoder(s.stamp, s.angle)
        if start is None:
            start = s.true_length
            if prior_offset is not None:
                est.set_prior(s.true_length + prior_offset, sigma, s.angle)
        est.on_colours(s.stamp, s.rgb)
        if sample is not None:
            return start - s.true_length, sample.length - s.true_length
    return None, None


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_a_right_prior_cuts_the_travel_and_a_wrong_one_declares_nothing_wrong(seed):
    alone, error = identify(None, seed)
    helped, helped_error = identify(0.0, seed)
    wrong, wrong_error = identify(1.0, seed)
    for offset in (DC, -DC, 2 * DC, 0.5):      # a whole mark off: the hard case
        travel, off_error = identify(offset, seed)
        assert travel is None or abs(off_error) < 0.02, (offset, travel, off_error)
    assert alone is not None and abs(error) < 0.02
    assert helped is not None and abs(helped_error) < 0.02
    assert helped < 0.5 * alone, (helped, alone)
    # 1 m off: the colours contradict it; what is published is the true length or nothing
    assert wrong is None or abs(wrong_error) < 0.02, (wrong, wrong_error)
    print(seed, round(alone, 3), round(helped, 3), wrong and round(wrong, 3))
