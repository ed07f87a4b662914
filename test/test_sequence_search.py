"""Sequence search: the per-interval elimination cost equals the trial-by-trial one, the
search keeps windows unique, never reports worse than De Bruijn, and is seeded; the noisy
objective (evidence against whole-mark shifts) agrees with elimination on clean data and
ranks sequences as the robust filter does."""
from fractions import Fraction
import json

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from cable_vernier.cli import main
from cable_vernier.config_file import load_config
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.initialization import evaluate, StreamNoise, summarize
from cable_vernier.core.sequence_search import (elimination_cost, Geometry, Objective,
                                                rotate_cyclic,
                                                search_sequence, shift_evidence_cost,
                                                swap_segments)
from cable_vernier.core.sequences import de_bruijn, is_window_unique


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


def test_search_finds_and_keeps_a_better_sequence():
    # best <= baseline holds by construction (the search starts at the baseline); here De
    # Bruijn is not the best 29 marks for dc 2, dm 1.6, so a few moves find a better one,
    # and the search must report the best sequence it met, not the start or the last one
    # (hot enough that it moved on to a worse one after the best).
    geometry = Geometry(2, Fraction('1.6'), sensors=6)
    lengths = 10 + 0.1 * np.arange(401)
    met = []
    base, best, done = search_sequence(3, 3, 29, geometry, lengths, iterations=6, seed=3,
                                       temperature=0.3,
                                       progress=lambda i, current, best: met.append(current))
    assert base.sequence == tuple(de_bruijn(3, 3, 29))
    assert best.key < base.key and best.mean < base.mean
    assert best.key == min(s.key for s in met) < met[-1].key
    assert is_window_unique(best.sequence, 3)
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


# --- the noisy objective: evidence against whole-mark shifts ---------------------------

def windows(sequence, n):
    return sorted(tuple(sequence[i:i + n]) for i in range(len(sequence) - n + 1))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 4), st.integers(2, 4))
def test_swap_segments_and_rotation_keep_every_window(seed, colours, window):
    rng = np.random.default_rng(seed)
    seq = de_bruijn(colours, window, colours ** window + window - 1)
    for _ in range(5):
        seq = rotate_cyclic(swap_segments(seq, window, rng), window, rng)
        assert len(seq) == colours ** window + window - 1
        assert is_window_unique(seq, window)
    # A transposition keeps the multiset of windows of any sequence, not only De Bruijn.
    other = [int(c) for c in rng.integers(1, colours + 1, size=40)]
    assert windows(swap_segments(other, window, rng), window) == windows(other, window)


def test_swap_segments_moves_somewhere():
    rng = np.random.default_rng(0)
    seq = de_bruijn(3, 3, 29)
    assert any(swap_segments(seq, 3, rng) != seq for _ in range(10))


def test_clean_shift_evidence_is_elimination_on_paper29():
    # Under the clean model one colour difference eliminates a shift; the shifts are the
    # last competitors of the elimination, so the shift-only cost cannot exceed it, and on
    # paper29 nothing else survives longer.
    lengths = np.arange(10.0, 50.0 + 1e-9, 0.05)
    for name in ('paper29', 'paper40'):
        cfg = load_config(name)
        for direction in ('coil', 'uncoil'):
            shifts = shift_evidence_cost(cfg, lengths, 0, 0, 0, 1e-6, direction)
            elimination = elimination_cost(cfg, lengths, direction, 10.0)[0]
            assert np.all(shifts <= elimination + 1e-9)
            if name == 'paper29':
                assert np.nanmean(shifts) == pytest.approx(np.nanmean(elimination), rel=1e-3)


def test_shift_evidence_grows_with_noise_and_confidence():
    cfg = load_config('paper29')
    lengths = np.arange(10.0, 50.0 + 1e-9, 0.1)

    def mean(**kw):
        return float(np.nanmean(shift_evidence_cost(cfg, lengths, **kw)))

    assert mean(misread=0.02) < mean(misread=0.05) < mean(misread=0.10)
    assert mean(alpha=1e-3) < mean(alpha=1e-6) < mean(alpha=1e-9)
    draws = shift_evidence_cost(cfg, lengths, draws=4, seed=5)
    assert draws.shape == (4, lengths.size)
    assert np.array_equal(draws, shift_evidence_cost(cfg, lengths, draws=4, seed=5), True)
    # Drawn noise is slower than the expected evidence (first-passage of a noisy walk).
    assert np.nanmean(draws) > mean()


def test_one_colour_cable_is_never_identified_by_colour():
    # Every mark the same colour: nothing but the cable's ends separates the shifts.
    cfg = WinchConfig.from_geometry(29, 2, Fraction('2.4'), sensors=6)
    lengths = np.arange(20.0, 30.0 + 1e-9, 0.5)
    assert np.isnan(shift_evidence_cost(cfg, lengths)).all()


def test_shift_evidence_ranks_like_the_robust_filter():
    # The objective must order sequences as the robust filter does on noisy data.
    base = load_config('paper29')
    good = base.with_sequence('13313113222323123332122111213')
    bad = base.with_sequence('31113133121222323332132211231')
    lengths = np.arange(10.0, 50.0 + 1e-9, 1.0)
    noise = StreamNoise(0.05, 0.05, 0.01)
    model = dict(misread=0.05, miss=0.05, spurious=0.01)
    robust = [summarize(evaluate(cfg, 'robust', lengths, noise=noise, seeds=(0, 1),
                                 params=model)).distance['mean'] for cfg in (good, bad)]
    proxy = [np.nanmean(shift_evidence_cost(cfg, lengths, draws=8)) for cfg in (good, bad)]
    assert robust[0] < robust[1] and proxy[0] < proxy[1]


def test_with_sequence_checks_like_a_file():
    base = load_config('paper40')
    other = base.with_sequence('3123121213333223221311221111331323312231')
    assert other.cable.window == 4 and other.palette == base.palette
    assert other.mast == base.mast and other.cable.marks == 40
    with pytest.raises(ConfigError) as info:
        load_config('paper29').with_sequence('1234')
    assert info.value.key == 'cable.sequence' and '4' in info.value.message
    with pytest.raises(ConfigError):
        load_config('paper29').with_sequence('1231231')        # window 123 repeats


def test_cli_noisy_objective_from_config(capsys):
    assert main(['optimize-sequence', '--config', 'paper29', '--objective', 'noisy',
                 '--iterations', '15', '--step', '0.2', '--draws', '2', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['objective'] == 'noisy'
    assert out['baseline']['sequence'] == '12312112213222323313111333212'
    assert out['best']['mean'] <= out['baseline']['mean']
    assert is_window_unique([int(c) for c in out['best']['sequence']], 3)
    assert main(['optimize-sequence', '--config', 'paper29', '--dc', '2']) == 2
    assert main(['optimize-sequence', '--config', 'paper29', '--colors', '4']) == 2
    assert main(['optimize-sequence', '--dc', '2', '--dm', '2']) == 2      # no --marks


def test_init_cost_config_with_other_sequence(capsys):
    sequence = '13313113222323123332122111213'
    assert main(['init-cost', '--config', 'paper29', '--sequence', sequence, '--method',
                 'elimination', '--step', '0.1', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    cfg = load_config('paper29').with_sequence(sequence)
    lengths = 10 + 0.1 * np.arange(401)
    assert out['distance']['mean'] == pytest.approx(
        np.nanmean(elimination_cost(cfg, lengths)[0]), abs=1e-9)
    assert main(['init-cost', '--config', 'paper29', '--sequence', '1234', '--method',
                 'elimination']) == 2
    assert 'sequence' in capsys.readouterr().err


def test_objective_rejects_nonsense():
    for bad in (dict(kind='fastest'), dict(alpha=0.0), dict(misread=1.0), dict(draws=-1),
                dict(max_travel=0.0)):
        with pytest.raises(ValueError):
            Objective(**{'kind': 'noisy', **bad})


def test_shipped_designed_sequence_is_paper29_with_better_marks():
    paper, designed = load_config('paper29'), load_config('paper29_designed')
    assert designed.mast == paper.mast and designed.palette == paper.palette
    assert designed.drum == paper.drum and designed.cable.marks == paper.cable.marks
    lengths = np.arange(10.0, 50.0 + 1e-9, 0.1)
    cost = [np.nanmean(shift_evidence_cost(cfg, lengths)) for cfg in (paper, designed)]
    assert cost[1] < 0.9 * cost[0]


def test_shipped_four_colour_sequence_beats_every_three_colour_one():
    paper, designed = load_config('paper29'), load_config('paper29_designed')
    four = load_config('paper29_4colours')
    assert four.mast == paper.mast and four.drum == paper.drum
    assert set(paper.palette) < set(four.palette) and len(set(four.cable.sequence)) == 4
    lengths = np.arange(10.0, 50.0 + 1e-9, 0.1)
    cost = [np.nanmean(shift_evidence_cost(cfg, lengths)) for cfg in (designed, four)]
    assert cost[1] < cost[0]
