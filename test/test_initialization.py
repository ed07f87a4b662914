"""Initialization filters: the paper's procedures on hand-checked cases, robustness on
seeded noisy runs, impossible data, warm start and reversals."""
from fractions import Fraction

import numpy as np
import pytest

from cable_vernier.config_file import load_config
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.events import EventTable
from cable_vernier.core.initialization import (
    EliminationFilter, RobustFilter, RobustParams, StreamNoise, WindowFilter, evaluate,
    make_filter, run_trial, simulate_events, summarize, trial_rng, wrong_tolerance)

SEQ = '12312112213222323313111333212'       # section 4
NOISY = dict(misread=0.05, miss=0.05, spurious=0.01)
CLEAN = dict(misread=0.0, miss=0.0, spurious=0.0)


def worked_example() -> WinchConfig:
    """Section 5.3: 29 marks every 2 m, 6 sensors every 1.6 m, h = 15.

    The paper's numbers come from eq. (6), rho = ns*dm - h + L0 - (ms - 1)*dc, with L0 the
    marked cable length K*dc = 58 m: that is eq. (4) plus dc + dm - h = -11.4 m, i.e. a dead
    length b = dc = 2 m instead of h - dm. With h = 15 and the default b the same list
    appears 11.4 m higher (test below).
    """
    return WinchConfig.from_mapping({
        'mast': {'height': 15, 'sensor_spacing': 1.6, 'sensors': 6},
        'cable': {'mark_spacing': 2, 'sequence': SEQ, 'dead_length': 2}})


def eq6(ns: int, ms: int) -> Fraction:
    """Eq. (6) by hand, exact: rho = ns*dm - h + L0 - (ms - 1)*dc, L0 = 58."""
    return ns * Fraction('1.6') - 15 + 58 - (ms - 1) * 2


def colour(mark: int) -> int:
    return int(SEQ[mark - 1])


def feed(filt, events):
    for travel, sensor, c in events:
        filt.on_odometry(travel)
        filt.on_event(travel, sensor, c)


def test_worked_example_hypotheses_by_hand():
    # Marks of colour 3 and the event at sensor 4 (eq. 6); next event: mark + 1 at
    # sensor 5, 0.4 m lower (dc - dm). Only rho > 0 counts: mark 26 gives -0.6.
    marks = [m for m in range(1, 30) if colour(m) == 3]
    assert marks == [3, 11, 15, 17, 18, 20, 24, 25, 26]
    hyps = sorted(((eq6(4, m), 5, colour(m + 1)) for m in marks if eq6(4, m) > 0),
                  reverse=True)
    paper = [(45.4, 5, 1), (29.4, 5, 2), (21.4, 5, 2), (17.4, 5, 3), (15.4, 5, 1),
             (11.4, 5, 1), (3.4, 5, 3), (1.4, 5, 3)]
    assert [(float(r), s, c) for r, s, c in hyps] == paper
    # The config reproduces eq. (6).
    assert worked_example().rho_offset == Fraction('-11.4')


def test_worked_example_elimination_first_two_steps():
    cfg = worked_example()
    filt = EliminationFilter(cfg)
    # Coiling from 21.5: the first event below is 21.4 (mark 15, colour 3, sensor 4).
    filt.on_odometry(-0.1)
    filt.on_event(-0.1, 4, 3)
    got = [(round(h.length, 6), h.next_event[1], h.next_event[2])
           for h in filt.hypotheses()]
    # The paper's list: current length, sensor and colour of the next event.
    assert sorted(got, reverse=True) == [(45.4, 5, 1), (29.4, 5, 2), (21.4, 5, 2),
                                         (17.4, 5, 3), (15.4, 5, 1), (11.4, 5, 1),
                                         (3.4, 5, 3), (1.4, 5, 3)]
    for h in filt.hypotheses():
        assert h.next_event[0] == pytest.approx(h.length - 0.4)
    assert not filt.identified
    # Second event: colour 2 at sensor 5 (21.0) leaves 29.4 and 21.4, now at 29 and 21.
    filt.on_odometry(-0.5)
    filt.on_event(-0.5, 5, 2)
    assert sorted(round(h.length, 6) for h in filt.hypotheses()) == [21.0, 29.0]
    assert not filt.identified
    # Next: 20.6 is two coincident pairs, (sensor 1, colour 2) and (sensor 6, colour 3);
    # 28.6 would be (1, 2) and (6, 2). One observation; 29 goes. The paper's "rho = 20.2
    # after 1.3 m" is one event late (DESIGN.md errata): we identify at 20.6 after 0.9 m.
    filt.on_odometry(-0.9)
    filt.on_event(-0.9, 1, 2)
    assert not filt.identified           # (1, 2) alone fits both
    filt.on_event(-0.9, 6, 3)
    assert filt.identified
    assert filt.length() == pytest.approx(20.6)
    assert filt.initial_length() == pytest.approx(21.5)


def test_worked_example_stream_and_default_dead_length():
    # The simulated stream gives the same first events as the paper.
    stream = simulate_events(worked_example(), 21.5, max_travel=1.0)
    first = [(round(e.true_length, 6), e.sensor, e.colour) for e in stream.events[:4]]
    assert first == [(21.4, 4, 3), (21.0, 5, 2), (20.6, 1, 2), (20.6, 6, 3)]
    # With b = h - dm (offset 0) the same hypotheses sit 11.4 m higher, plus mark 26
    # (10.8 m) which the paper's geometry puts below 0.
    cfg = WinchConfig.from_geometry(SEQ, 2, Fraction('1.6'), height=15, sensors=6)
    filt = EliminationFilter(cfg)
    feed(filt, [(-0.1, 4, 3)])
    assert sorted(round(h.length - 11.4, 6) for h in filt.hypotheses()) == \
        [-0.6, 1.4, 3.4, 11.4, 15.4, 17.4, 21.4, 29.4, 45.4]


def test_window_by_hand():
    cfg = WinchConfig.from_geometry(SEQ, 2, Fraction('2.4'), sensors=6)
    # Coiling: sensor 1 sees marks 3, 4, 5 (colours 3, 1, 2): mark 5, rho = (29-5)*2 = 48.
    filt = WindowFilter(cfg)
    feed(filt, [(-0.5, 1, 3), (-2.5, 1, 1)])
    assert not filt.identified
    feed(filt, [(-4.5, 1, 2)])
    assert filt.identified
    assert filt.length() == pytest.approx(48.0)
    assert filt.initial_length() == pytest.approx(52.5)
    # Paying out reads the sequence backwards: colours 2, 1, 3 at sensor 2 = marks 5, 4, 3
    # and mark 3 at sensor 2 is rho = 26*2 + 2.4 = 54.4.
    filt = WindowFilter(cfg)
    feed(filt, [(0.5, 2, 2), (2.5, 2, 1), (4.5, 2, 3)])
    assert filt.length() == pytest.approx(54.4)


def test_window_colour_not_on_cable_fails():
    cfg = WinchConfig.from_geometry(SEQ, 2, Fraction('2.4'), sensors=6)
    filt = make_filter('window', cfg)
    feed(filt, [(-0.5, 1, 4), (-2.5, 1, 1), (-4.5, 1, 2)])   # colour 4 is not on the cable
    assert filt.failed and not filt.identified and filt.length() is None


@pytest.mark.parametrize('method', ['elimination', 'robust'])
def test_impossible_sequence_is_unidentified(method):
    cfg = worked_example()
    filt = make_filter(method, cfg, **(CLEAN if method == 'robust' else {}))
    # The same sensor twice 5 cm apart, then a colour that cannot follow: no cable does that.
    feed(filt, [(-0.1, 4, 3), (-0.15, 4, 3), (-0.2, 4, 3), (-0.25, 4, 3)])
    assert filt.failed
    assert not filt.identified and filt.length() is None and filt.initial_length() is None


def test_robust_noisy_model_never_guesses_on_garbage():
    cfg = load_config('paper29')
    filt = make_filter('robust', cfg, **NOISY)
    rng = np.random.default_rng(7)
    travel = 0.0
    for _ in range(120):                 # dense random detections: no cable explains them
        travel -= float(rng.uniform(0.0, 0.05))
        filt.on_odometry(travel)
        filt.on_event(travel, int(rng.integers(1, 7)), int(rng.integers(1, 4)))
    assert not filt.identified
    assert filt.failed


def test_robust_clean_model_matches_elimination_on_clean_data():
    cfg = WinchConfig.from_geometry(SEQ, 2, Fraction('1.6'), sensors=6)
    lengths = np.arange(10.0, 50.0, 0.37)
    elim = evaluate(cfg, 'elimination', lengths)
    rob = evaluate(cfg, 'robust', lengths, params=CLEAN)
    assert all(r.identified and not r.wrong for r in elim + rob)
    mean_e = np.mean([r.distance for r in elim])
    mean_r = np.mean([r.distance for r in rob])
    assert abs(mean_r - mean_e) <= 0.05 * mean_e


def test_robust_noisy_runs_are_never_wrong():
    cfg = load_config('paper29')
    lengths = np.arange(10.0, 50.0, 0.53)
    noise = StreamNoise(0.05, 0.05, 0.01, jitter=0.002, odometry_error=0.005)
    results = evaluate(cfg, 'robust', lengths, noise=noise, seeds=(1, 2), params=NOISY)
    summary = summarize(results)
    assert summary.wrong == 0
    assert summary.identified >= 0.97 * summary.trials


def test_robust_declares_only_at_its_confidence():
    # "Never wrong" on a few dozen streams holds at 1 - 1e-3 as well as at 1 - 1e-6: the
    # posterior of every declared length must itself reach 1 - alpha, and a looser alpha
    # must declare sooner on the same streams.
    cfg = load_config('paper29')
    noise = StreamNoise(0.05, 0.05, 0.01)
    starts = np.arange(12.0, 48.0, 1.3)
    distance = {}
    for alpha in (1e-3, 1e-6):
        filt = make_filter('robust', cfg, **NOISY, alpha=alpha)
        doubt = []
        for i, start in enumerate(starts):
            stream = simulate_events(cfg, float(start), noise=noise, rng=trial_rng(5, i))
            result = run_trial(filt, stream, float(start), wrong_tolerance(cfg))
            assert result.identified and not result.wrong, (alpha, start, result)
            doubt.append(1.0 - filt.posterior)
            distance.setdefault(alpha, []).append(result.distance)
        assert max(doubt) <= alpha, (alpha, max(doubt))
    assert np.mean(distance[1e-3]) < 0.8 * np.mean(distance[1e-6])


def test_elimination_on_noisy_data_can_fail_but_robust_recovers():
    # One misread colour kills the true hypothesis of the paper's procedure.
    cfg = worked_example()
    events = [(-0.1, 4, 3), (-0.5, 5, 1)]        # 21.0 is really colour 2
    elim = make_filter('elimination', cfg)
    feed(elim, events)
    assert not any(abs(h.length - 21.0) < 1e-6 for h in elim.hypotheses())
    stream = simulate_events(cfg, 21.5, max_travel=10)
    robust = make_filter('robust', cfg, **NOISY)
    feed(robust, events)
    feed(robust, [(e.travel, e.sensor, e.colour) for e in stream.events[2:]])
    assert robust.identified
    assert robust.initial_length() == pytest.approx(21.5, abs=1e-6)


@pytest.mark.parametrize('method', ['elimination', 'robust'])
def test_reversals_and_stops(method):
    cfg = load_config('paper29')
    params = CLEAN if method == 'robust' else {}
    tol = wrong_tolerance(cfg)
    for i, start in enumerate(np.arange(12.0, 48.0, 1.73)):
        # Coil 0.3 m, stop, pay out 0.9 m, coil 4 m.
        stream = simulate_events(cfg, float(start), path=[0, -0.3, -0.3, 0.6, -3.4])
        filt = make_filter(method, cfg, **params)
        result = run_trial(filt, stream, float(start), tol)
        assert not result.wrong, (start, result)
        assert result.identified, (start, result)
    noisy = StreamNoise(0.05, 0.05, 0.01)
    if method == 'robust':
        for i, start in enumerate(np.arange(12.0, 48.0, 1.73)):
            stream = simulate_events(cfg, float(start), path=[0, -0.7, 0.8, -9],
                                     noise=noisy, rng=trial_rng(3, i))
            result = run_trial(make_filter('robust', cfg, **NOISY), stream, float(start),
                               tol)
            assert not result.wrong, (start, result)


def test_window_restarts_after_reversal():
    cfg = WinchConfig.from_geometry(SEQ, 2, Fraction('2.4'), sensors=6)
    filt = WindowFilter(cfg)
    # Two marks coiling, then paying out: the marks come back in reverse, the run restarts.
    feed(filt, [(-0.5, 1, 3), (-2.5, 1, 1), (-1.5, 1, 1)])
    assert not filt.identified
    feed(filt, [(0.5, 1, 3), (2.5, 1, 2)])
    assert filt.identified


def test_warm_start_good_prior_and_wrong_prior():
    cfg = load_config('paper29')
    lengths = np.arange(10.0, 50.0, 0.71)
    noise = StreamNoise(0.05, 0.05, 0.01)
    cold = summarize(evaluate(cfg, 'robust', lengths, noise=noise, params=NOISY))
    good = evaluate(cfg, 'robust', lengths, noise=noise, params=NOISY, prior_offset=0.0,
                    prior_sigma=0.5)
    off = evaluate(cfg, 'robust', lengths, noise=noise, params=NOISY, prior_offset=3.0,
                   prior_sigma=0.5)
    warm = summarize(good)
    assert warm.wrong == 0 and warm.identified == warm.trials
    assert warm.distance['mean'] < cold.distance['mean']
    # 3 m off: never the prior's length (nor any wrong one).
    for result in off:
        assert not result.wrong
    # A prior 3 m (6 sigma) off: the events still identify the true length, not the prior's.
    filt = make_filter('robust', cfg, **NOISY, prior_length=30.0, prior_sigma=0.5)
    stream = simulate_events(cfg, 27.0, noise=noise, rng=trial_rng(0, 0))
    result = run_trial(filt, stream, 27.0, wrong_tolerance(cfg))
    assert result.identified and not result.wrong, result
    assert filt.initial_length() == pytest.approx(27.0, abs=0.01)


def dc2_dm16() -> WinchConfig:
    return WinchConfig.from_geometry(SEQ, 2, Fraction('1.6'), sensors=6)


def test_warm_start_trusted_prior_declares_at_the_first_event():
    # Clean data and model, a prior at the truth (sigma 0.5) trusted (outlier 1e-9, no
    # conditional check): when neither neighbour mark of the first event's mark has its
    # colour, every other candidate is >= 2 dc = 8 sigma away and the first event
    # identifies. The declared posterior must include the cluster's timing tail (with
    # only the +-5 sigma gate, ~1e-5 of it was left out and 1e-6 was never reached).
    cfg = dc2_dm16()
    t = EventTable.from_config(cfg)
    for start in np.arange(20.0, 40.0, 0.37):
        stream = simulate_events(cfg, float(start))
        first = stream.events[0]
        index = int(np.nonzero((np.abs(t.rho / t.scale - first.true_length) < 1e-9)
                               & (t.sensor == first.sensor))[0][0])
        mark = int(t.mark[index])
        if 1 < mark < len(SEQ) and colour(mark - 1) != colour(mark) != colour(mark + 1):
            break
    else:
        pytest.fail('no such initial length')
    trusted = dict(CLEAN, prior_outlier=1e-9, prior_confirm=None)
    warm = make_filter('robust', cfg, **trusted, prior_length=float(start), prior_sigma=0.5)
    cold = make_filter('robust', cfg, **CLEAN)
    for filt in (warm, cold):
        feed(filt, [(first.travel, first.sensor, first.colour)])
    assert warm.identified and not cold.identified
    assert warm.length() == pytest.approx(first.true_length, abs=1e-9)


def test_warm_start_clean_within_about_one_event_and_never_a_wrong_prior():
    # The mixture prior with outlier 1e-5 and no conditional check: most lengths are
    # declared at the second detection (the first leaves the +-dc candidates of the same
    # colour, 4 sigma away, e^-8 each), the prior's uniform part still keeps a 3 m-off
    # prior (1 m from a candidate, the truth 6 sigma away) from declaring on its own.
    cfg = dc2_dm16()
    lengths = np.arange(10.0, 50.0, 0.37)
    mixture = dict(CLEAN, prior_outlier=1e-5, prior_confirm=None)
    cold = evaluate(cfg, 'robust', lengths, params=CLEAN)
    good = evaluate(cfg, 'robust', lengths, params=mixture, prior_offset=0.0, prior_sigma=0.5)
    assert all(r.identified and not r.wrong for r in good + cold)
    quick = sum(r.events <= 2 for r in good) / len(good)
    assert quick > 0.6 > sum(r.events <= 2 for r in cold) / len(cold)
    assert summarize(good).distance['mean'] < 0.8 * summarize(cold).distance['mean']
    for offset in (3.0, -3.0):
        off = evaluate(cfg, 'robust', lengths, params=mixture, prior_offset=offset,
                       prior_sigma=0.5)
        assert not any(r.wrong for r in off)
    # Trusting the prior more (outlier 1e-9) is what a 3 m-off prior punishes.
    trusted = dict(CLEAN, prior_outlier=1e-9, prior_confirm=None)
    off = evaluate(cfg, 'robust', lengths, params=trusted, prior_offset=3.0, prior_sigma=0.5)
    assert any(r.wrong for r in off)


def test_prior_alone_is_never_declared():
    cfg = load_config('paper29')
    event = [(-0.1, 3, 3)]
    flat = make_filter('robust', cfg, **CLEAN)
    feed(flat, event)
    flat.on_odometry(-0.2)
    alive = [h for h in flat.hypotheses() if h.probability > 0.01]
    assert len(alive) >= 2 and not flat.identified      # the events alone cannot tell
    # A tight prior exactly on one of them, even with the conditional check off (the
    # mixture alone): the prior's uniform part bounds its weight below 1/alpha.
    start = alive[1].length + 0.2
    for confirm in (1e-4, None):
        filt = make_filter('robust', cfg, **CLEAN, prior_length=start, prior_sigma=0.01,
                           prior_confirm=confirm)
        feed(filt, event)
        filt.on_odometry(-0.2)
        assert not filt.identified


def test_hypotheses_report_next_event_and_stop_changes_nothing():
    cfg = worked_example()
    filt = make_filter('robust', cfg, **CLEAN)
    feed(filt, [(-0.1, 4, 3)])
    before = filt.hypotheses()
    for _ in range(5):
        filt.on_odometry(-0.1)          # stopped
    after = filt.hypotheses()
    assert [h.length for h in before] == [h.length for h in after]
    top = sorted(h.length for h in after[:8])
    assert top == pytest.approx([1.4, 3.4, 11.4, 15.4, 17.4, 21.4, 29.4, 45.4], abs=0.01)
    assert sum(h.probability for h in after[:8]) == pytest.approx(1.0, abs=1e-4)
    paper = {45.4: 1, 29.4: 2, 21.4: 2, 17.4: 3, 15.4: 1, 11.4: 1, 3.4: 3, 1.4: 3}
    for h in after[:8]:
        rho, sensor, c = h.next_event
        assert rho == pytest.approx(h.length - 0.4, abs=0.01) and sensor == 5
        assert c == paper[round(h.length, 1)]


def test_bad_input_is_a_clear_error():
    cfg = load_config('paper29')
    with pytest.raises(ValueError, match='unknown method'):
        make_filter('guess', cfg)
    with pytest.raises(ValueError):
        RobustParams(misread=1.5)
    with pytest.raises(ValueError):
        RobustParams(prior_length=3.0)
    for method in ('window', 'elimination', 'robust'):
        filt = make_filter(method, cfg)
        with pytest.raises(ValueError, match='sensor'):
            filt.on_event(-0.1, 0, 1)
        with pytest.raises(ValueError, match='finite'):
            filt.on_odometry(float('nan'))
        assert not filt.identified and not filt.failed


def test_robust_filter_uses_absence_of_events():
    # Coiling 1 m without any detection: the most probable initial lengths are those
    # that predict the fewest events on the way (each predicted event unseen costs q).
    cfg = load_config('paper29')
    filt = RobustFilter(cfg, RobustParams(**NOISY))
    filt.on_odometry(-1.0)
    table = EventTable.from_config(cfg)
    rho = table.rho / table.scale
    grid = np.arange(1.005, 68.0, 0.01)
    crossed = np.searchsorted(rho, grid) - np.searchsorted(rho, grid - 1.0)
    best = filt.hypotheses()[0]
    x0 = best.length + 1.0
    best_crossed = np.searchsorted(rho, x0) - np.searchsorted(rho, x0 - 1.0)
    assert best_crossed == crossed.min()
    assert crossed.max() > crossed.min()
    assert not filt.identified and filt.sigma() is None


def test_sigma_grows_with_travel_after_identification():
    cfg = worked_example()
    for method, params in (('elimination', {}), ('robust', CLEAN)):
        filt = make_filter(method, cfg, **params)
        feed(filt, [(-0.1, 4, 3), (-0.5, 5, 2), (-0.9, 1, 2), (-0.9, 6, 3)])
        assert filt.identified
        near = filt.sigma()
        filt.on_odometry(-1.2)        # before the next event (20.2): nothing missed
        assert filt.length() == pytest.approx(20.3)
        assert filt.sigma() > near > 0


def test_make_filter_parameters():
    cfg = load_config('paper29')
    # One parameter set for every method: the paper's filters ignore the error model.
    for method in ('window', 'elimination', 'robust'):
        filt = make_filter(method, cfg, misread=0.05, miss=0.05, spurious=0.01,
                           odometry_sigma_rel=0.01, prior_length=30.0, prior_sigma=0.5)
        assert filt.method == method
    with pytest.raises(ValueError, match='does not take'):
        make_filter('elimination', cfg, misred=0.05)
    with pytest.raises(ValueError, match='does not take'):
        make_filter('robust', cfg, alfa=1e-3)
    assert make_filter('robust', cfg, params=RobustParams.clean(), alpha=1e-3).params.alpha \
        == 1e-3


def test_poisson_tail():
    from math import exp
    from cable_vernier.core.initialization import poisson_tail
    assert poisson_tail(0, 2.0) == 1.0
    assert poisson_tail(1, 2.0) == pytest.approx(1 - exp(-2.0))
    assert poisson_tail(3, 2.0) == pytest.approx(1 - exp(-2.0) * (1 + 2 + 2))
    assert poisson_tail(2, 1e-9) == pytest.approx(0.5e-18, rel=1e-6)


@pytest.mark.parametrize('direction', ['coil', 'uncoil'])
def test_paper_filters_exact_on_clean_data_both_directions(direction):
    cfg = load_config('paper40')
    lengths = np.arange(10.0, 50.0, 0.29)
    for method in ('window', 'elimination'):
        summary = summarize(evaluate(cfg, method, lengths, direction=direction))
        assert summary.wrong == 0 and summary.identified == summary.trials
    # The window method moves (n - 1) marks at least, elimination far less.
    assert summarize(evaluate(cfg, 'window', lengths, direction=direction)).distance['min'] \
        >= 3 * 1.5
