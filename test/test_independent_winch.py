"""The estimator on bags of an independent winch model (issue 13; doc/independent.md).

The bags come from test/independent/: a drum, cable, mast and sensors modelled from physics
without the package's simulator, written by the official mcap writer without the package's
bag code, and replayed through the public command line (`cable-vernier replay`) with the
winch configuration an integrator writes from measurements (bare radius + cable diameter).
Each run is short (63 s of winch time at 400 Hz): identification while coiling, three
crossings of the layer change near 38.5 m (the first, then one each way), a stop over plain
cable with a 4 ms glint on one sensor, and a stop with a mark under sensor 3 (2 % per-sample
misreads: flicker at rest). bench/bench_independent.py runs the long version.
Bounds: the issue's targets (5 mm after identification with the drum content given, 5 mm on
every re-crossing, no healthy sensor reported stuck), the physical bound of a first
crossing nobody could predict (|dr| / r x the travel to the next event, doubled for the
second event that confirms it), and never a wrong length (5 cm).
"""
from __future__ import annotations

import re

import pytest

from independent.bag_writer import write_bag
from independent.evaluate import WRONG, read_outputs, replay_cli, score
from independent.scenarios import (MARK_STOP, PLAIN_STOP, VARIANTS, build, write_files)

SEED = 0
TARGET = 0.005       # m, issue 13's max error targets
RATE = 400.0         # Hz, encoder and colour readings
JITTER = 0.002       # m, what one event's centre may be off (sampling at 2 mm of travel)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """One bag per drum (plain, nested), written once, replayed with several configurations."""
    folder = tmp_path_factory.mktemp('independent')
    made = {}
    for drum in ('plain', 'nested', 'tolerances'):   # each its own bag
        _, mast, run = build(VARIANTS[f'{drum}_given'], SEED, short=True, rate=RATE)
        made[drum] = (run, mast, write_bag(folder / f'{drum}_bag', run))
    return folder, made


def replay(bags, variant_name: str, drum: str) -> dict:
    folder, made = bags
    run, mast, bag = made[drum]
    variant = VARIANTS[variant_name]
    config, params = write_files(variant, folder / variant_name)
    out = folder / variant_name / 'out'
    report = replay_cli(bag, config, params, out)
    stamps, lengths, diagnostics = read_outputs(out)
    figures = score(run, stamps, lengths, diagnostics, report)
    figures['report'] = report['winches'][0]
    figures['run'] = run
    figures['mast'] = mast
    return figures


@pytest.fixture(scope='module')
def plain_given(bags):
    return replay(bags, 'plain_given', 'plain')


@pytest.fixture(scope='module')
def plain_learned(bags):
    return replay(bags, 'plain_learned', 'plain')


@pytest.fixture(scope='module')
def nested_given(bags):
    return replay(bags, 'nested_given', 'nested')


def never_wrong(figures: dict) -> None:
    assert figures['identified']
    assert figures['wrong_samples'] == 0, f'{figures["wrong_samples"]} lengths over {WRONG} m'
    assert figures['gaps'] == [] and figures['lost'] == 0


def test_the_bag_is_read_as_written(plain_given):
    run, report = plain_given['run'], plain_given['report']
    counters = report['counters']
    assert counters['joint_states'] == counters['color_readings'] == run.times.size
    assert counters['bad_joint_states'] == counters['bad_color_readings'] == 0
    # truth every 5th sample: the lengths after the last one are not compared
    assert report['truth'] and report['samples'] - 5 <= report['compared'] <= report['samples']
    # the CLI's own figures agree with ours from its output bag
    assert plain_given['max'] == pytest.approx(report['max'], abs=2e-5)


def test_plain_drum_content_given(plain_given):
    never_wrong(plain_given)
    assert plain_given['initialized_at'] < 20.0
    assert plain_given['max'] <= TARGET, plain_given['crossings']
    assert plain_given['rms'] <= 0.001
    assert plain_given['layer_geometry'] == 'predicted'


def test_first_layer_radius_given_as_the_bare_drum(bags):
    """The integrator writes the bare drum's radius under first_layer_radius (d/2 off)."""
    figures = replay(bags, 'axis_misread_given', 'plain')
    never_wrong(figures)
    assert figures['max'] <= TARGET


def test_plain_drum_learned_recrossings(plain_learned):
    never_wrong(plain_learned)
    assert plain_learned['recrossing_max'] <= TARGET, plain_learned['crossings']
    first = [c for c in plain_learned['crossings'] if c['nth'] == 0]
    assert first, 'the run must cross the change after the identification'
    # a learned change is found by the events after it: two of them
    assert first[0]['max'] <= 2 * first[0]['bound'] + JITTER, first[0]


def test_nested_layers_first_crossing_physics(nested_given):
    never_wrong(nested_given)
    first = [c for c in nested_given['crossings'] if c['nth'] == 0][0]
    assert first['max'] <= 2 * first['bound'] + JITTER, first


def test_nested_layers_recrossings(nested_given):
    # the configuration states a plain drum: the first crossing told the model otherwise
    assert nested_given['recrossing_max'] <= TARGET, nested_given['crossings']


def test_nested_layers_learned_recrossings(bags):
    figures = replay(bags, 'nested_learned', 'nested')
    never_wrong(figures)
    assert figures['recrossing_max'] <= TARGET, figures['crossings']


def stops(figures: dict, length: float) -> list[tuple]:
    """Sensor reports while the drum stood at `length`."""
    run = figures['run']
    at = run.times[abs(run.length - length) < 1e-9]
    return [r for r in figures['sensor_reports'] if at[0] <= r[0] <= at[-1] + 2.0]


def test_no_false_fault_on_flicker_at_a_mark(plain_given):
    assert stops(plain_given, MARK_STOP) == []


def test_no_false_fault_on_a_glint_at_rest(plain_given):
    assert stops(plain_given, PLAIN_STOP) == []


def test_mast_and_marks_off_stated_exact(bags):
    # Sensors up to 2.5 mm off and marks with 3 mm print errors (4.8 mm max), drum right,
    # offsets stated as known exactly (0). The strain model took the length at 26 s with a
    # strain of -4.1e-4 (compression) fitted to them and stayed about 20 mm short to the
    # end (max 21.4 mm, RMS 16.9 mm). The events contradict the stated tolerances: the
    # estimator says so on /diagnostics, naming a sensor and a mark, and learns them.
    figures = replay(bags, 'tolerances_given', 'tolerances')
    never_wrong(figures)
    # no worse than one event read with the worst sensor offset and the worst mark error
    mast = figures['mast']
    bound = abs(mast.sensor_offsets).max() + abs(mast.mark_errors).max() + JITTER
    assert figures['max'] <= bound, figures['crossings']
    warning = figures['calibration_warning']
    assert warning is not None, 'the stated tolerances were never found wrong'
    stamp, level, message = warning
    assert level == 'WARN' and stamp < 30.0, warning
    assert re.search(r'contradict the stated .* sensor \d .* mark \d+', message), message


def test_no_calibration_warning_when_the_tolerances_hold(plain_given):
    # the mast and cable exact, the default 2 / 1.5 mm stated (checked against 4 / 3 mm)
    assert plain_given['calibration_warning'] is None, plain_given['calibration_warning']


@pytest.mark.parametrize('variant', ['tolerances_default', 'tolerances_calibrated'])
def test_mast_and_marks_off_calibrated(bags, variant):
    figures = replay(bags, variant, 'tolerances')
    never_wrong(figures)
    mast = figures['mast']
    bound = abs(mast.sensor_offsets).max() + abs(mast.mark_errors).max() + JITTER
    assert figures['max'] <= bound, figures['crossings']


def test_the_model_itself():
    """The model's own physics: a layer holds the arc length of its helix, a nested layer's
    radius steps by its pitch, and every true event sits where eq. (4) puts it."""
    import numpy as np
    from independent.winch_model import Drum
    drum = Drum(bare_radius=0.098, diameter=0.004, turns=50.0, crossover=0.0,
                coiled_at_zero=70.0)
    helix = 2 * np.pi * 50.0 * np.hypot(0.1, 0.004 / (2 * np.pi))
    first = drum.layer_changes()[0]
    assert 70.0 - first['length'] == pytest.approx(helix, rel=1e-6)
    nested = Drum(bare_radius=0.098, diameter=0.004, pitch=0.00348, turns=48.6,
                  crossover=0.5, coiled_at_zero=70.0)
    change = nested.layer_changes()[0]
    assert change['r_outer'] - change['r_inner'] == pytest.approx(0.00348)
    _, mast, run = build(VARIANTS['plain_given'], SEED, short=True, rate=RATE)
    k = len(mast.sequence)
    at = np.interp(run.events[:, 0], run.times, run.length)
    rho = (k - run.events[:, 2]) * mast.mark_spacing + (run.events[:, 1] - 1) * 2.4
    assert run.events.shape[0] > 50
    assert np.abs(at - rho).max() < 2e-4     # linear interpolation between samples
