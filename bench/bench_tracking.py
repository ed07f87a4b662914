"""Benchmark: the tracking estimator's cost per call and its accuracy, one winch.

Inputs are recorded first from the core simulator on config/scenarios/paper29_60m.yaml
(1 kHz encoder + 1 kHz colour readings, the scenario's whole trajectory), then fed to
``LengthEstimator`` with every call timed. Side by side on the same inputs, in the same run:
a baseline loop that only converts the inputs (float() of the stamp and angle, tolist() of
the readings), the floor any consumer pays. Prints one JSON object: per-call latency
percentiles of on_encoder and on_colours (us), the speed as a multiple of real time for the
estimator and for the baseline, and the accuracy row of ``cable-vernier benchmark``.

Then the layer changes (issue 13), on the drum scenarios of config/scenarios/ (drum_recross,
drum_bare_radius, drum_nested), each on several seeds, with the drum content given (the
scenario's ``coiled_at_zero``) and learned (None): per run the RMS and max error, the
largest error over the first crossings of each layer change and over the re-crossings, and
each first crossing against its physical bound (|dr| / r x the travel to the next used
event, ``commands.benchmark.crossings``); on the same runs, the encoder-only baseline with
the best constant radius. ``--seeds N`` (default 3), ``--no-drum`` skips them.
"""
import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from cable_vernier.commands.benchmark import (estimator_params, run_benchmark,  # noqa: E402
                                              stats)
from cable_vernier.config_file import load_config, load_scenario  # noqa: E402
from cable_vernier.core.estimator import LengthEstimator  # noqa: E402
from cable_vernier.core.simulator import WinchSimulator  # noqa: E402


def percentiles(ns):
    a = np.array(ns, dtype=float) / 1000.0
    return {'p50': float(np.percentile(a, 50)), 'p99': float(np.percentile(a, 99)),
            'max': float(a.max())}


DRUM_SCENARIOS = ('drum_recross', 'drum_bare_radius', 'drum_nested')


def drum_run(job):
    """One drum scenario, seed and mode: its figures (mm)."""
    name, seed, mode = job
    scenario = replace(load_scenario(name), seed=seed)
    config = load_config(scenario.config)
    params = estimator_params(scenario)
    if mode == 'learned':
        params = replace(params, coiled_at_zero=None)
    result = run_benchmark(scenario, config, params)
    result.pop('_series')
    mm = 1e3
    summary = result['crossing_summary']
    return {'scenario': name, 'seed': seed, 'drum_content': mode,
            'rms_mm': mm * result['vernier']['rms'], 'max_mm': mm * result['vernier']['max'],
            'first_crossing_max_mm': mm * summary['first_max'],
            'recrossing_max_mm': mm * summary['recross_max'],
            're_crossings': summary['re_crossings'],
            'first_crossings': [{'change': r['change'], 'direction': r['direction'],
                                 'max_mm': mm * r['max'], 'bound_mm': mm * r['bound']}
                                for r in result['crossings'] if r['first']],
            'encoder_fitted_max_mm': mm * result['encoder_fitted']['max'],
            'lost': result['lost'], 'tracked_fraction': result['tracked_fraction'],
            'sensor_health': result['sensor_health']}


def drum_figures(seeds):
    jobs = [(name, load_scenario(name).seed + 100 * k, mode) for name in DRUM_SCENARIOS
            for k in range(seeds) for mode in ('given', 'learned')]
    with ProcessPoolExecutor(max_workers=2) as pool:
        rows = list(pool.map(drum_run, jobs))
    worst = {}
    for mode in ('given', 'learned'):
        mine = [r for r in rows if r['drum_content'] == mode]
        worst[mode] = {'recrossing_max_mm': max(r['recrossing_max_mm'] for r in mine),
                       'first_crossing_max_mm': max(r['first_crossing_max_mm'] for r in mine),
                       'rms_max_mm': max(r['rms_mm'] for r in mine),
                       'lost': sum(r['lost'] for r in mine)}
    return {'runs': rows, 'worst': worst}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=3, help='seeds per drum scenario')
    parser.add_argument('--no-drum', action='store_true', help='skip the drum scenarios')
    args = parser.parse_args()
    scenario = load_scenario('paper29_60m')
    config = load_config(scenario.config)
    sim = WinchSimulator(config, scenario, seed=scenario.seed)
    inputs = [(s.stamp, s.angle, s.rgb, s.true_length) for s in sim.run()]
    duration = inputs[-1][0] - inputs[0][0]

    start = time.perf_counter()
    total = 0.0
    for stamp, angle, rgb, _ in inputs:
        total += float(stamp) + float(angle)
        rgb.tolist()
    baseline = time.perf_counter() - start

    est = LengthEstimator(config, estimator_params(scenario))
    clock = time.perf_counter_ns
    enc, col = [], []
    errors = []
    start = time.perf_counter()
    for stamp, angle, rgb, truth in inputs:
        t0 = clock()
        sample = est.on_encoder(stamp, angle)
        t1 = clock()
        est.on_colours(stamp, rgb)
        t2 = clock()
        enc.append(t1 - t0)
        col.append(t2 - t1)
        if sample is not None:
            errors.append(sample.length - truth)
    wall = time.perf_counter() - start
    print(json.dumps({
        'scenario': scenario.name, 'samples': len(inputs), 'duration_s': duration,
        'on_encoder_us': percentiles(enc), 'on_colours_us': percentiles(col),
        'estimator_x_realtime': duration / wall,
        'baseline_convert_only_x_realtime': duration / baseline,
        'estimator_over_baseline_time': wall / baseline,
        'accuracy_m': stats(np.array(errors)),
        'events_used': est.counters['events_used'],
        'events_rejected': est.counters['events_rejected'],
        'drum': None if args.no_drum else drum_figures(args.seeds),
    }, indent=2))


if __name__ == '__main__':
    main()
