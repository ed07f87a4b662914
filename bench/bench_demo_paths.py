"""Benchmark: the demo over topics against the demo over CANopen (issue #16's target: the
same max error within 1 mm on the same seed), two ways, on each seed.

1. Lockstep (``cable_vernier.app.demo_lockstep.compare_paths``, no ROS graph, simulated
   time): the same winches once over the topic path and once through the real CANopen
   protocol (CiA 406 encoders and CiA 402 drives as canopen LocalNodes on python-can's
   virtual bus, decoded by the bridge's classes). Deterministic: these are the figures to
   judge by. Per winch: max and RMS of each path and their difference (CANopen minus topics),
   the largest drum angle difference (encoder counts).
2. Live (``cable-vernier demo --via ros|canopen --seed S --json``, each run its own process,
   the paths alternating): N runs per path, per winch the mean and the sample standard
   deviation of the max error, and the difference of the means (CANopen minus topics) with
   its standard error sqrt(s_ros^2/N + s_co^2/N). The live demo is one Python process that
   falls behind on a busy machine, so two runs on one seed differ (timing): read these as
   they are, with the load average reported beside them.

    rosns python bench/bench_demo_paths.py [--seeds 0,1,2] [--runs 3] [--duration 45]
                                           [--no-live] [--no-lockstep]
                                           [--paths ros,canopen]

Prints one JSON object (figures in mm).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from cable_vernier.app.demo import DemoOptions  # noqa: E402

PATHS = ('ros', 'canopen')
paths = list(PATHS)        # --paths


def mm(value):
    return None if value is None else round(value * 1000.0, 4)


def lockstep(seed, duration):
    from cable_vernier.app.demo_lockstep import compare_paths
    result = compare_paths(DemoOptions(seed=seed, duration=duration))
    return {'winches': {w['name']: {
        'max_ros': mm(w['max']['ros']), 'max_canopen': mm(w['max']['canopen']),
        'max_difference': mm(w['max_difference']),
        'rms_ros': mm(w['rms']['ros']), 'rms_canopen': mm(w['rms']['canopen']),
        'rms_difference': mm(w['rms_difference']),
        'angle_difference_counts_max': w['angle_difference_counts_max'],
        'samples': w['samples']['canopen'],
        'same_samples': w['samples']['ros'] == w['samples']['canopen']}
        for w in result['winches']},
        'worst_max_difference': mm(result['worst_max_difference']),
        'wall_s': {k: round(v, 1) for k, v in result['wall_time'].items()}}


def live_run(via, seed, duration):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    start = time.monotonic()
    load = os.getloadavg()[0]
    result = subprocess.run([sys.executable, '-m', 'cable_vernier.cli', 'demo', '--via', via,
                             '--seed', str(seed), '--duration', str(duration), '--json',
                             '--plot', ''], capture_output=True, text=True, env=env,
                            timeout=1200)
    if result.returncode != 0:
        return {'error': (result.stderr.strip().splitlines() or ['?'])[-1],
                'load_1min': round(load, 2)}
    out = json.loads(result.stdout)
    return {'wall_s': round(time.monotonic() - start, 1), 'load_1min': round(load, 2),
            'max': {w['name']: mm(w['max']) for w in out['winches']},
            'rms': {w['name']: mm(w['rms']) for w in out['winches']}}


def spread(values):
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else None
    return mean, sd


def live(seed, runs, duration):
    raw = {via: [] for via in paths}
    for _ in range(runs):
        for via in paths:          # alternating: a change of load hits both paths
            raw[via].append(live_run(via, seed, duration))
            print(f'seed {seed} {via} run {len(raw[via])}: {json.dumps(raw[via][-1])}',
                  file=sys.stderr, flush=True)
    ok = {via: [r for r in raw[via] if 'max' in r] for via in paths}
    names = sorted(set().union(*(r['max'] for via in paths for r in ok[via])))
    winches = {}
    for name in names:
        entry = {}
        stats = {}
        for via in paths:
            values = [r['max'][name] for r in ok[via] if r['max'].get(name) is not None]
            if not values:
                continue
            mean, sd = spread(values)
            stats[via] = (mean, sd, len(values))
            entry[f'max_{via}'] = values
            entry[f'max_{via}_mean'] = round(mean, 3)
            entry[f'max_{via}_sd'] = None if sd is None else round(sd, 3)
        if len(stats) == 2:
            (ma, sa, na), (mb, sb, nb) = stats['ros'], stats['canopen']
            entry['mean_difference'] = round(mb - ma, 3)
            entry['standard_error'] = (round(math.sqrt(sa ** 2 / na + sb ** 2 / nb), 3)
                                       if sa is not None and sb is not None else None)
        winches[name] = entry
    return {'runs': raw, 'winches': winches}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='0,1,2')
    parser.add_argument('--runs', type=int, default=3, help='live runs per path and seed')
    parser.add_argument('--duration', type=float, default=45.0)
    parser.add_argument('--no-live', action='store_true')
    parser.add_argument('--no-lockstep', action='store_true')
    parser.add_argument('--paths', default='ros,canopen', help='live paths (default both)')
    args = parser.parse_args()
    paths[:] = args.paths.split(',')
    seeds = [int(s) for s in args.seeds.split(',')]
    result = {'benchmark': 'demo_paths', 'seeds': seeds, 'duration': args.duration,
              'runs': args.runs, 'cpu_count': os.cpu_count(),
              'load_1min_start': round(os.getloadavg()[0], 2), 'lockstep': {}, 'live': {}}
    for seed in seeds:
        if not args.no_lockstep:
            result['lockstep'][seed] = lockstep(seed, args.duration)
            print(f'seed {seed} lockstep: {json.dumps(result["lockstep"][seed])}',
                  file=sys.stderr, flush=True)
        if not args.no_live:
            result['live'][seed] = live(seed, args.runs, args.duration)
    worst = [r['worst_max_difference'] for r in result['lockstep'].values()]
    result['lockstep_worst_max_difference'] = (max(abs(v) for v in worst)
                                               if worst and None not in worst else None)
    result['load_1min_end'] = round(os.getloadavg()[0], 2)
    print(json.dumps(result, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
