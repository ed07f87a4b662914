"""The estimator never publishes a wrong cable length (a seeded grid, core + pipeline only).

Each case drives ``WinchPipeline`` (the live node's input path, no rclpy) with a simulated
winch: auto-init style coiling (or paying out), the stop, a trajectory with reversals. Every
published length is compared with the simulator's truth; wrong = |error| > max(5 sigma, 5 cm)
or > 10 cm (bench/bench_safety.py runs the larger grid and has the definitions).
"""
from __future__ import annotations

from pathlib import Path
import sys

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'bench'))
import bench_safety  # noqa: E402


def describe(row):
    return (f'{row["length"]} m seed {row["seed"]} geometry {row["geometry"]} {row["rate"]} '
            f'Hz {row["noise"]} drum {row["drum"]} strain {row["strain"]}: '
            f'{row["declarations"]} declarations, {row["wrong_declarations"]} wrong '
            f'{row["wrong_declaration_rows"]}, {row["wrong_samples"]} wrong samples, worst '
            f'{row["worst_error"]:+.4f} m')


@pytest.mark.parametrize('case', bench_safety.grid(quick=True),
                         ids=lambda c: '-'.join(str(v) for v in c.values()))
def test_no_wrong_declaration_on_the_grid(case):
    row = bench_safety.run_case(**case)
    assert row['declarations'] >= 1, describe(row)      # it did identify (not vacuous)
    assert row['wrong_declarations'] == 0, describe(row)
    assert row['wrong_samples'] == 0, describe(row)


@pytest.mark.parametrize('strain', [0.003, -0.005])
def test_a_strained_cable_is_not_declared_at_its_nominal_length(strain):
    # Regression: a static strain e shifts every event by e L (L the mark's distance from
    # the cable end), which the plain model took for the length: at 45 m with 0.3 % strain
    # the node declared a length 0.14 m short with sigma 2 mm, and published it for seconds.
    # The declaration now waits until the strain model knows the length to 1 cm.
    row = bench_safety.run_case(45.0, 1, 'unknown', 200.0, 'paper29_60m', strain=strain)
    assert row['declarations'] >= 1, describe(row)
    assert row['wrong_declarations'] == 0, describe(row)
    assert row['wrong_samples'] == 0, describe(row)
    assert abs(row['first_declaration']['error']) < 0.03, describe(row)


def test_the_check_sees_a_length_off_by_40_cm():
    # The same grading on a run whose published lengths are shifted by 0.4 m must fail.
    row = bench_safety.run_case(22.0, 3, 'unknown', 100.0, 'paper29_60m', perturb=0.4)
    assert row['declarations'] >= 1
    assert row['wrong_declarations'] == row['declarations']
    assert row['wrong_samples'] == row['published']


@pytest.mark.parametrize('offset', [0.3, 2.0])
def test_a_stale_warm_start_prior_is_never_published(offset):
    # Regression: the node's warm start (state file, warm_start_sigma 5 cm) tracked at once;
    # a prior 0.3 m off (the drum turned, or the encoder restarted, while the node was down)
    # was published for ~4 s at 35 m before the length was lost, and one 2 m (= dc) off
    # passed a 2-event confirmation. Priors now go to the identification filter.
    row = bench_safety.run_case(35.0, 1, 'unknown', 200.0, 'paper29_60m', prior=offset)
    assert row['declarations'] >= 1, describe(row)
    assert row['wrong_declarations'] == 0, describe(row)
    assert row['wrong_samples'] == 0, describe(row)


@pytest.mark.parametrize('error', [-3.0, 3.0, 10.0])
def test_a_wrong_coiled_at_zero_is_dropped_not_trusted(error):
    # Regression: coiled_at_zero 3-10 m off (an integrator's mistake) put the predicted
    # layer changes metres from the real ones. The estimator stepped the radius where the
    # cable did not change layer and missed the real change, and its events were rejected
    # as outliers: at 35 m the published length drifted 42 mm with a sigma of ~1.3 mm
    # (32 sigma) before the length was lost. Now the events that contradict the geometry
    # make the estimator learn the layers from the events, as without geometry (29 mm at
    # most here: two rejected events from two sensors are needed to drop it).
    import logging
    logging.disable(logging.WARNING)
    try:
        row = bench_safety.run_case(35.0, 1, 'known', 200.0, 'paper29_60m',
                                    coiled_error=error)
    finally:
        logging.disable(logging.NOTSET)
    assert row['declarations'] >= 1, describe(row)
    assert row['wrong_samples'] == 0, describe(row)
    assert abs(row['worst_error']) < 0.035, describe(row)
    assert row['lost'] == 0, describe(row)
    # Dropped, or (3 m: one change seen, a drum of the configured kind with the content,
    # first radius and turns moved fits it) refitted where the events put the change.
    assert row['layer_geometry'] in ('dropped', 'predicted'), describe(row)
    assert row['layer_geometry'] == 'dropped' or abs(error) < 5.0, describe(row)
    # From the first contradicting event on, sigma carries the suspected change (24 sigma
    # without it); what is left is the stretch before that event, as without geometry.
    assert row['worst_error_sigmas'] < 15, describe(row)


def test_a_right_coiled_at_zero_is_kept():
    from cable_vernier.config_file import load_config
    from cable_vernier.core.estimator import LengthEstimator
    row = bench_safety.run_case(35.0, 2, 'known', 200.0, 'misreads5', coiled_error=0.5)
    assert row['wrong_samples'] == 0 and row['declarations'] >= 1, describe(row)
    assert row['layer_geometry'] == 'predicted', describe(row)   # 5 % misreads: not dropped
    # the status says which layer model is in use
    est = LengthEstimator(load_config('paper29'), bench_safety.estimator_params('known'))
    assert est.status()['layer_geometry'] == 'predicted'
    assert LengthEstimator(load_config('paper29')).status()['layer_geometry'] == 'learned'
