"""Benchmark (issue 13): the mast and the cable as built, over several seeds.

For config/scenarios/paper29_60m_tolerances.yaml (sensors up to 4 mm off k dm, marks up to
3 mm off, 5 % per-sample colour flicker, the drum as configured) and
config/scenarios/paper29_60m_flicker.yaml (10 % flicker, stops with marks under sensors, the
mast and the cable exact, learned as by default), each seed draws a new mast and cable
(``tolerances`` draws from the scenario seed) and new noise. Side by side on the same
samples: the estimator learning the offsets (its defaults, ``estimator.sensor_offset_sigma``
2 mm / ``mark_error_sigma`` 1.5 mm, unless the scenario gives them) and the same estimator
with them fixed at nominal (both 0). Per run: RMS / max error against the simulator's
truth; the max after each travel mark (m of cable moved since the first published length) and the
travel after which every error stays <= 5 mm; the offsets' common shift (mean o_k + mean
m_k1: not observable from the events, so a bias of -common that no calibration can remove)
and the RMS with it taken out; the fraction of samples beyond 3 sigma; sensors flagged,
losses, geometry dropped; what was learned against the truth (their differences).

    .venv/bin/python bench/bench_calibration.py [--seeds 29 1 2 3 4] [--jobs 2]

prints one JSON object (progress on stderr).
"""
import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from cable_vernier.commands.benchmark import estimator_params, stats  # noqa: E402
from cable_vernier.config_file import load_config, load_scenario  # noqa: E402
from cable_vernier.core.estimator import LengthEstimator  # noqa: E402
from cable_vernier.core.simulator import SimScenario, WinchSimulator  # noqa: E402
from cable_vernier.core.sim_tolerances import Tolerances  # noqa: E402

TRAVEL_MARKS = (0, 25, 50, 75, 100, 150, 200)
LIMIT = 0.005


def with_seed(scenario: SimScenario, config, seed: int, data: dict) -> SimScenario:
    """The scenario with another seed: new noise and a newly drawn mast and cable."""
    tolerances = Tolerances.from_mapping(data, config.mast.sensors, config.cable.marks, seed)
    return replace(scenario, seed=seed, tolerances=tolerances)


def one(job):
    name, seed, learn = job
    scenario = load_scenario(name)
    config = load_config(scenario.config)
    scenario = with_seed(scenario, config, seed, load_scenario_bounds(name))
    params = estimator_params(scenario)
    if not learn:
        params = replace(params, sensor_offset_sigma=0.0, mark_error_sigma=0.0)
    est = LengthEstimator(config, params)
    rows = []
    travel = 0.0
    last = None
    start = time.perf_counter()
    for s in WinchSimulator(config, scenario, seed=seed).run():
        sample = est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
        if sample is not None:
            if last is not None:
                travel += abs(s.true_length - last)
            last = s.true_length
            rows.append((sample.length - s.true_length, sample.sigma, travel))
    data = np.array(rows)
    error, sigma, moved = data[:, 0], data[:, 1], data[:, 2]
    tol = scenario.tolerances
    common = (float(np.mean(tol.sensor_offsets)) if tol.sensor_offsets else 0.0) + (
        float(np.mean(tol.mark_errors)) if tol.mark_errors else 0.0)
    over = np.flatnonzero(np.abs(error) > LIMIT)
    settled = float(moved[over[-1]]) if over.size else 0.0
    out = {
        'scenario': name, 'seed': seed, 'learned': learn,
        'error_m': stats(error),
        'max_after_travel_m': {str(x): float(np.max(np.abs(error[moved >= x])))
                               for x in TRAVEL_MARKS if np.any(moved >= x)},
        'travel_until_within_5mm_m': settled, 'travel_total_m': float(moved[-1]),
        'common_shift_m': common,
        # the events sit c from nominal, the estimate assumes c - common: error ~ -common
        'rms_without_common_shift_m': float(np.sqrt(np.mean((error + common) ** 2))),
        'beyond_3_sigma': float(np.mean(np.abs(error) > 3.0 * sigma)),
        'sensor_failures': est.counters['sensor_failures'],
        'colour_flicker': est.counters['colour_flicker'],
        'lost': est.counters['lost'], 'geometry_dropped': est.geometry_dropped,
        'final_state': est.state.value, 'wall_s': time.perf_counter() - start,
    }
    cal = est.calibration
    if learn and tol.sensor_offsets:
        o = np.array([v for v, _ in cal.sensor_offsets()])
        m = np.array([v for v, _ in cal.mark_errors()])
        to = np.array(tol.sensor_offsets)
        tm = np.array(tol.mark_errors)
        out['calibration'] = {
            'pairs': cal.pairs, 'refused': cal.refused,
            'sensor_gap_max_m': float(np.max(np.abs((o - o.mean()) - (to - to.mean())))),
            'mark_gap_rms_m': float(np.sqrt(np.mean(((m - m.mean()) - (tm - tm.mean())) ** 2))),
            'common_sigma_m': math.sqrt(cal.common_variance)}
    print(f'{name} seed {seed} learned {learn}: rms {1e3 * out["error_m"]["rms"]:.2f} mm, '
          f'max {1e3 * out["error_m"]["max"]:.2f} mm', file=sys.stderr, flush=True)
    return out


def load_scenario_bounds(name: str) -> dict:
    """The scenario file's ``tolerances:`` section as written (bounds, not draws)."""
    from cable_vernier.config_file import read_yaml, resolve_config_path
    return dict(read_yaml(resolve_config_path(f'scenarios/{name}.yaml')).get('tolerances')
                or {})


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--seeds', type=int, nargs='+', default=[29, 1, 2, 3, 4])
    parser.add_argument('--jobs', type=int, default=2)
    args = parser.parse_args()
    jobs = [('paper29_60m_tolerances', seed, learn) for seed in args.seeds
            for learn in (True, False)]
    jobs += [('paper29_60m_flicker', seed, True) for seed in args.seeds]
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(one, jobs))
    summary = {}
    for name, learn in (('paper29_60m_tolerances', True), ('paper29_60m_tolerances', False),
                        ('paper29_60m_flicker', True)):
        sel = [r for r in runs if r['scenario'] == name and r['learned'] == learn]
        summary[f'{name}{" learned" if learn else ""}'] = {
            'seeds': [r['seed'] for r in sel],
            'rms_max_m': max(r['error_m']['rms'] for r in sel),
            'max_max_m': max(r['error_m']['max'] for r in sel),
            'max_after_100m_max_m': max(r['max_after_travel_m'].get('100', math.nan)
                                        for r in sel),
            'travel_until_within_5mm_max_m': max(r['travel_until_within_5mm_m'] for r in sel),
            'rms_without_common_shift_max_m': max(r['rms_without_common_shift_m']
                                                  for r in sel),
            'sensor_failures': sum(r['sensor_failures'] for r in sel),
            'lost': sum(r['lost'] for r in sel),
            'geometry_dropped': sum(bool(r['geometry_dropped']) for r in sel)}
    print(json.dumps({'summary': summary, 'runs': runs}, indent=1))


if __name__ == '__main__':
    main()
