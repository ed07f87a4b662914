"""An identification is published only once the events confirm it, strained cable or not.

The identification filter is wrapped so that it declares a wrong length (by a Vernier
step, a mark spacing, ...; bench/bench_confirmation.py runs the larger grid): whatever the
estimator then does, no published length may be wrong. With the honest filter, a strained
cable must still get a length: the strain-free model cannot confirm it (its events sit e L
from their nominal lengths, 2 cm apart per mark at 1 % strain), the strain model must.
"""
from __future__ import annotations

import math
from pathlib import Path
import re
import sys

import pytest

from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'bench'))
from bench_confirmation import simulate as run  # noqa: E402  (the benchmark's runs)

CONFIG = load_config('paper29')


@pytest.mark.parametrize('known', [True, False], ids=['geometry', 'no-geometry'])
@pytest.mark.parametrize('strain', [0.01, 0.003, -0.005, 0.0])
def test_a_strained_cable_is_identified_and_published_right(strain, known):
    # Regression: with the drum geometry given and 1 % strain the identification was never
    # confirmed (restarted 6-7 times in 60 s of auto-init, nothing published).
    published, wrong, worst, est = run(30.0, offset=0.0, strain=strain, known=known)
    assert published > 1000, (published, est.transitions[-3:])
    assert wrong == 0, worst
    assert worst < 0.03
    # The colours of the events since the identification: every shift is far behind
    # (~37-46 nats here, 8-10 events that tell the closest one apart).
    assert est.status()['shift_margin'] > 20.0


def refusals(est: LengthEstimator) -> list[str]:
    """Why each identification was refused before it was published."""
    head = 'identification not confirmed: '
    return [reason[len(head):] for _, _, _, reason in est.transitions
            if reason.startswith(head)]


@pytest.mark.parametrize('known', [True, False], ids=['geometry', 'no-geometry'])
@pytest.mark.parametrize('strain', [0.01, 0.0])
@pytest.mark.parametrize('offset', [0.0, 0.4, -0.4, 0.8, 2.0, -2.0, 4.0, -4.0])
def test_a_wrong_identification_is_never_published(offset, strain, known):
    # 0.4 m is paper29's Vernier step (dm - dc): a strain model free to choose e could
    # read it as 1-2 % strain at these levers. 2 and 4 m are whole marks (dc): every event
    # comes at the predicted travel, only colours tell; before the shift check such a
    # length passed the 2-event confirmation and was published for 4-18 s.
    published, wrong, worst, est = run(30.0, offset=offset, strain=strain, known=known)
    assert wrong == 0, (published, worst, est.transitions[-4:])
    refused = refusals(est)
    if offset == 0.0:
        # The honest filter on the same run: its identification is confirmed and published.
        assert published > 1000 and abs(worst) < 0.03, (published, worst)
        assert est.state.value == 'tracking'
        assert 'confirmed by 2 events' in est.transitions[-1][3]
        return
    # Every identification of this filter is wrong: none may be published, and each is
    # refused for a reason: its events do not fit, or the colours name the true length.
    assert published == 0 and est.length is None, (published, est.transitions[-4:])
    assert refused and len(refused) == est.counters['init_restarts'], est.transitions
    for reason in refused:
        assert (re.fullmatch(r'\d+ events in a row do not fit', reason)
                or reason.startswith(f'the colours favour the length {-offset:+.1f} m away')
                ), reason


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
    assert est.shift_margin >= est.params.shift_confirm
    assert math.isnan(LengthEstimator(CONFIG).shift_margin)


def test_a_vernier_step_off_on_a_short_strained_cable_is_not_confirmed_by_strain():
    # Regression (a first version of the strain confirmation): at 14 m a length 0.4 m off
    # fitted the strain model with e = -2.9 % and a radius 17 % off over its first wide
    # gates, was published, and drifted to 0.99 m off before it was lost.
    published, wrong, worst, est = run(14.0, offset=0.4, strain=0.003, known=False, seed=1)
    assert wrong == 0, (published, worst, est.transitions[-4:])
