"""Benchmark: the vectorised dm sweep against a plain-Python loop over the same sweep.

84 marks every 0.7 m (Table 3's last row), a 15 m mast, 10,000 dm values from 1 m by 0.5 mm
(15 sensors down to 2). The plain loop is timed on every 10th dm (1,000 values) and
extrapolated to the whole sweep; its results are compared with the vectorised ones on those
dm. Prints one JSON object.
"""
from collections import Counter
from fractions import Fraction
import json
import os
import platform
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from cable_vernier.core.events import EventTable  # noqa: E402
from cable_vernier.core.optimize import sweep_dm  # noqa: E402

DC = Fraction('0.7')
MARKS = 84
HEIGHT = Fraction(15)
DM_MIN = Fraction(1)
DM_STEP = Fraction('0.0005')
VALUES = 10_000
DM_MAX = DM_MIN + (VALUES - 1) * DM_STEP
SUBSET = 10            # the loops run on every SUBSET-th dm
REPEATS = 5


def plain_python(dc_t, dm_t, sensors, marks, scale):
    """One dm the straightforward way: Python ints, a set, sorted, a Counter."""
    rho = sorted({a * dc_t + b * dm_t for a in range(marks) for b in range(sensors)} - {0})
    steps = [y - x for x, y in zip(rho, rho[1:])]
    counts = Counter(steps)
    smallest = min(counts)
    mean = (rho[-1] - rho[0]) / len(steps) / scale
    variance = statistics.variance([s / scale for s in steps])
    return len(rho), rho[-1], smallest, counts[smallest], mean, variance


def main():
    progress = sys.stderr
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        sweep = sweep_dm(DC, MARKS, HEIGHT, DM_MIN, DM_MAX, DM_STEP)
        times.append(time.perf_counter() - start)
    vectorised = min(times)
    print(f'bench_optimize: vectorised sweep of {len(sweep)} dm: best {vectorised:.3f} s',
          file=progress)

    subset = range(0, len(sweep), SUBSET)
    scale = sweep.scale
    dc_t = int(DC * scale)
    start = time.perf_counter()
    plain = [plain_python(dc_t, int(sweep.dm[i]), int(sweep.sensors[i]), MARKS, scale)
             for i in subset]
    plain_time = time.perf_counter() - start
    print(f'bench_optimize: plain Python on {len(plain)} dm: {plain_time:.3f} s',
          file=progress)

    start = time.perf_counter()
    tables = [EventTable(MARKS, DC, Fraction(int(sweep.dm[i]), scale), int(sweep.sensors[i]))
              for i in subset]
    for t in tables:
        t.deltas(), t.mean_delta, t.variance_delta
    table_time = time.perf_counter() - start
    print(f'bench_optimize: EventTable loop on {len(tables)} dm: {table_time:.3f} s',
          file=progress)

    agree = True
    for i, p in zip(subset, plain):
        c = sweep.candidate(i)
        got = (c.distinct, int(c.rho_max * scale), int(c.min_delta * scale), c.min_count)
        if got != p[:4] or abs(c.mean - p[4]) > 1e-12 or abs(c.variance - p[5]) > 1e-9:
            agree = False
            break

    factor = len(sweep) / len(plain)
    plain_full = plain_time * factor
    result = {
        'bench': 'optimize',
        'sweep': {'dc': float(DC), 'marks': MARKS, 'height': float(HEIGHT),
                  'dm_min': float(DM_MIN), 'dm_max': float(DM_MAX), 'dm_step': float(DM_STEP),
                  'dm_values': len(sweep), 'sensors_max': int(sweep.sensors.max()),
                  'sensors_min': int(sweep.sensors.min()), 'ticks_per_metre': scale},
        'vectorised_s': round(vectorised, 4),
        'vectorised_runs_s': [round(t, 4) for t in times],
        'plain_python_s': round(plain_full, 3),
        'plain_python_measured_s': round(plain_time, 3),
        'plain_python_measured_on': len(plain),
        'plain_python_extrapolated': True,
        'event_table_loop_s': round(table_time * factor, 3),
        'event_table_loop_measured_on': len(tables),
        'speedup_vs_plain_python': round(plain_full / vectorised, 1),
        'speedup_vs_event_table_loop': round(table_time * factor / vectorised, 1),
        'target_s': 1.0,
        'meets_target': vectorised < 1.0,
        'results_agree_on_subset': agree,
        'python': platform.python_version(),
        'cpus': os.cpu_count(),
    }
    print(json.dumps(result, indent=2))
    return 0 if agree else 1


if __name__ == '__main__':
    sys.exit(main())
