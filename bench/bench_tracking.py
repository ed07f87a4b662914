"""Benchmark: the tracking estimator's cost per call and its accuracy, one winch.

Inputs are recorded first from the core simulator on config/scenarios/paper29_60m.yaml
(1 kHz encoder + 1 kHz colour readings, the scenario's whole trajectory), then fed to
``LengthEstimator`` with every call timed. Side by side on the same inputs, in the same run:
a baseline loop that only converts the inputs (float() of the stamp and angle, tolist() of
the readings), the floor any consumer pays. Prints one JSON object: per-call latency
percentiles of on_encoder and on_colours (us), the speed as a multiple of real time for the
estimator and for the baseline, and the accuracy row of ``cable-vernier benchmark``.
"""
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from cable_vernier.commands.benchmark import estimator_params, stats  # noqa: E402
from cable_vernier.config_file import load_config, load_scenario  # noqa: E402
from cable_vernier.core.estimator import LengthEstimator  # noqa: E402
from cable_vernier.core.simulator import WinchSimulator  # noqa: E402


def percentiles(ns):
    a = np.array(ns, dtype=float) / 1000.0
    return {'p50': float(np.percentile(a, 50)), 'p99': float(np.percentile(a, 99)),
            'max': float(a.max())}


def main():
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
    }, indent=2))


if __name__ == '__main__':
    main()
