"""Sequence search: the per-interval elimination cost equals the trial-by-trial one, the
search keeps windows unique, never reports worse than De Bruijn, and is seeded."""
from fractions import Fraction
import json

import numpy as np

from cable_vernier.cli import main
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.initialization import evaluate
from cable_vernier.core.sequence_search import Geometry, elimination_cost, search_sequence
from cable_vernier.core.sequences import is_window_unique


def test_interval_cost_equals_trials():
    cfg = WinchConfig.from_geometry('12312112213222323313111333212', 2, Fraction('1.6'),
                                    sensors=6)
    lengths = 10 + 0.07 * np.arange(500)
    for direction in ('coil', 'uncoil'):
        fast, events = elimination_cost(cfg, lengths, direction, max_travel=10)
        slow = evaluate(cfg, 'elimination', lengths, direction=direction)
        assert np.allclose(fast, [r.distance for r in slow], atol=1e-9)
        assert list(events) == [r.events for r in slow]


def test_search_is_seeded_and_valid():
    geometry = Geometry(2, Fraction('1.6'), sensors=6)
    lengths = 10 + 0.05 * np.arange(801)
    base, best, done = search_sequence(3, 3, 29, geometry, lengths, iterations=25, seed=3)
    again = search_sequence(3, 3, 29, geometry, lengths, iterations=25, seed=3)[1]
    assert done == 25 and best.sequence == again.sequence
    assert is_window_unique(best.sequence, 3) and len(best.sequence) == 29
    assert best.mean <= base.mean
    # The reported mean is the real cost of the reported sequence.
    check = elimination_cost(geometry.config(best.sequence, 3), lengths)[0]
    assert np.nanmean(check) == best.mean


def test_cli(capsys):
    assert main(['optimize-sequence', '--marks', '20', '--dc', '3', '--dm', '2.5',
                 '--sensors', '6', '--iterations', '5', '--step', '0.1', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {'baseline', 'best', 'gain', 'iterations'}
    assert out['best']['mean'] <= out['baseline']['mean']
    assert main(['optimize-sequence', '--marks', '40', '--dc', '2', '--dm', '1.6',
                 '--sensors', '6']) == 2       # 3 colours, window 3: at most 29 marks
