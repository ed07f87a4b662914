"""An identification is published only once the events confirm it, strained cable or not.

The identification filter is wrapped so that it declares a wrong length (by a Vernier
step, a mark spacing, ...): whatever the estimator then does, no published length may be
wrong. With the honest filter, a strained cable must still get a length: the strain-free
model cannot confirm it (its events sit e L from their nominal lengths, 2 cm apart per mark
at 1 % strain), the strain model must.
"""
from __future__ import annotations

import pytest

from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator

CONFIG = load_config('paper29')


class OffsetFilter:
    """The real identification filter, but its identified length is ``offset`` off."""

    def __init__(self, real, offset: float) -> None:
        self.real = real
        self.offset = offset

    def __getattr__(self, name):
        return getattr(self.real, name)

    def length(self):
        length = self.real.length()
        return None if length is None else length + self.offset


class LyingEstimator(LengthEstimator):
    offset = 0.0

    def _make_filter(self):
        return OffsetFilter(super()._make_filter(), self.offset)


def run(length: float, strain: float, offset: float, known: bool, seed: int = 1):
    sc = SimScenario.from_mapping({
        'initial_length': length, 'rate': 200.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
        'sensors': {'jitter': 0.001, 'misread': 0.02, 'miss': 0.02},
        'strain': {'static': strain},
        'trajectory': [{'length': length - 8.0, 'speed': 0.4},
                       {'length': length - 3.0, 'speed': 0.4}]}, CONFIG)
    params = (EstimatorParams(coiled_at_zero=62.5, path_length=16.0) if known
              else EstimatorParams())
    est = LyingEstimator.__new__(LyingEstimator)
    est.offset = offset
    LengthEstimator.__init__(est, CONFIG, params)
    sim = WinchSimulator(CONFIG, sc, seed=seed)
    published = wrong = 0
    worst = 0.0
    for s in sim.run(max_time=200.0):
        sample = est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
        if sample is None:
            continue
        published += 1
        error = sample.length - s.true_length
        worst = max(worst, abs(error))
        wrong += abs(error) > 0.1 or abs(error) > max(5.0 * sample.sigma, 0.05)
    return published, wrong, worst, est


@pytest.mark.parametrize('known', [True, False], ids=['geometry', 'no-geometry'])
@pytest.mark.parametrize('strain', [0.01, 0.003, -0.005, 0.0])
def test_a_strained_cable_is_identified_and_published_right(strain, known):
    # Regression: with the drum geometry given and 1 % strain the identification was never
    # confirmed (restarted 6-7 times in 60 s of auto-init, nothing published).
    published, wrong, worst, est = run(30.0, strain, 0.0, known)
    assert published > 1000, (published, est.transitions[-3:])
    assert wrong == 0, worst
    assert worst < 0.03


@pytest.mark.parametrize('known', [True, False], ids=['geometry', 'no-geometry'])
@pytest.mark.parametrize('strain', [0.01, 0.0])
@pytest.mark.parametrize('offset', [0.4, -0.4, 0.8, 2.0, -2.0, 4.0, -4.0])
def test_a_wrong_identification_is_never_published(offset, strain, known):
    # 0.4 m is paper29's Vernier step (dm - dc): a strain model free to choose e could
    # read it as 1-2 % strain at these levers. 2 and 4 m are whole marks (dc): every event
    # comes at the predicted travel, only colours tell; before the shift check such a
    # length passed the 2-event confirmation and was published for 4-18 s.
    published, wrong, worst, est = run(30.0, strain, offset, known)
    assert wrong == 0, (published, worst, est.transitions[-4:])


def test_a_length_set_one_mark_off_is_dropped_by_the_colours():
    # Manual initialization wrong by exactly dc: no event is ever out of its gate in time,
    # the colours of the marks alone refute it.
    sc = SimScenario.from_mapping({
        'initial_length': 30.0, 'rate': 200.0,
        'sensors': {'jitter': 0.001},
        'trajectory': [{'length': 22.0, 'speed': 0.4}]}, CONFIG)
    est = LengthEstimator(CONFIG)
    sim = WinchSimulator(CONFIG, sc, seed=4)
    first = True
    wrong_published = 0
    for s in sim.run(max_time=100.0):
        sample = est.on_encoder(s.stamp, s.angle)
        if first:
            est.set_length(s.true_length + 2.0, 0.001)
            first = False
        est.on_colours(s.stamp, s.rgb)
        if sample is not None and abs(sample.length - s.true_length) > 0.1:
            wrong_published += 1
    reasons = [reason for _, _, _, reason in est.transitions]
    assert any('colours favour the length -2.0 m away' in r for r in reasons), reasons
    # It was published until the colours told (set_length is trusted at once), but not
    # for long: 3 events that tell the shift apart, ~1.5 m of the 8 m here.
    assert 0 < wrong_published < 0.25 * sim.t * 200.0
    assert est.state.value == 'tracking' and abs(est.length - sim.rho) < 0.01
