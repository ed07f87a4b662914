"""Benchmark: the memory of ``cable-vernier replay`` over the soak's 8-winch bag (one simulated
hour at 100 Hz by default: joint_states, color_readings and true_cable_length per winch,
``bench_soak.build_bag``), side by side with the same command from another commit (the
baseline) on the same bag in the same run.

Each replay runs as ``python -m cable_vernier.cli replay BAG --config paper29 --json`` in a
subprocess with PYTHONPATH at the code under test; its VmRSS (/proc/PID/status) is sampled
every --sample s, and its peak comes from the kernel (``os.wait4`` ru_maxrss). Reported per
code: RSS at 10 %, 50 % and 100 % of the replay's wall time, the peak, the wall time, and
each winch's figures; then the differences of the figures between the two (RMS and max to
rounding, p99 within the histogram's resolution, see doc/bags.md).

    .venv/bin/python bench/bench_replay_memory.py --baseline main          # builds the bag
    .venv/bin/python bench/bench_replay_memory.py --bag /tmp/soak_bag --baseline main

The baseline is ``git archive REF`` of this repository unpacked into a temporary directory.

``--speed``: also the replay's speed, the two codes alternating (ROUNDS rounds, each a fresh
subprocess timing ``replay_bag`` best of REPEATS, the reading of the bag included, the
interpreter's start not), on bench_replay's bag (one winch, 1 kHz, 20 s, no truth) and on a
short soak bag (8 winches with truth, --speed-minutes); the current code both ways:
keeping every sample (``keep_samples=True``, the library's default) and streaming only (the
command line's default). Prints one JSON object.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

from bench_soak import rss_mb  # noqa: E402 - the soak's RSS reading (psutil, else /proc)


def replay(tree, bag, sample):
    """One replay of ``bag`` with the code in ``tree``: RSS series, peak, report."""
    env = {**os.environ, 'PYTHONPATH': tree}
    with tempfile.TemporaryFile('w+', encoding='utf-8') as out, \
            tempfile.TemporaryFile('w+', encoding='utf-8') as err:
        started = time.monotonic()
        proc = subprocess.Popen([sys.executable, '-m', 'cable_vernier.cli', 'replay', bag,
                                 '--config', 'paper29', '--json'], stdout=out, stderr=err,
                                env=env, cwd=tree)
        series = []
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            rss = rss_mb(proc.pid)
            if rss is not None:
                series.append((time.monotonic() - started, rss))
            time.sleep(sample)
        wall = time.monotonic() - started
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        text, errors = out.read(), err.read()
    result = {'exit_code': proc.returncode, 'wall_s': round(wall, 1),
              'peak_rss_mb': round(usage.ru_maxrss / 1024, 1)}
    if proc.returncode != 0:
        result['stderr_tail'] = errors.strip().splitlines()[-5:]
        return result, None
    if series:
        def at(fraction):
            t = fraction * series[-1][0]
            return round(min(series, key=lambda s: abs(s[0] - t))[1], 1)
        result['rss_mb'] = {'at_10_percent': at(0.1), 'at_50_percent': at(0.5),
                            'at_100_percent': round(series[-1][1], 1),
                            'max_sampled': round(max(r for _, r in series), 1),
                            'samples': len(series),
                            'series': [round(r, 1) for _, r in series[::max(1, len(series)
                                                                            // 20)]]}
    return result, json.loads(text)


TIMED = """
import inspect, json, sys, time
from cable_vernier.bag.replay import replay_bag
from cable_vernier.config_file import load_config
path, repeats, keep = sys.argv[1], int(sys.argv[2]), sys.argv[3] == '1'
config = load_config('paper29')
options = {} if 'keep_samples' not in inspect.signature(replay_bag).parameters else {
    'keep_samples': keep}
wall = cpu = None
for _ in range(repeats):
    start, start_cpu = time.perf_counter(), time.process_time()
    replay_bag(path, config=config, **options)
    seconds, cpu_s = time.perf_counter() - start, time.process_time() - start_cpu
    wall = seconds if wall is None else min(wall, seconds)
    cpu = cpu_s if cpu is None else min(cpu, cpu_s)
print(json.dumps([wall, cpu]))
"""


def speed(trees, bags, rounds, repeats):
    """Best replay time per (bag, code), wall and CPU (the process's own: less disturbed by
    the other jobs of a shared machine), the codes alternating in every round, their order
    reversed every other round."""
    runs = [('baseline', trees['baseline'], True)] if 'baseline' in trees else []
    runs += [('current_keep_samples', trees['current'], True),
             ('current_streaming', trees['current'], False)]
    out = {}
    for bag_name, (path, bag_seconds) in bags.items():
        wall, cpu = {}, {}
        for k in range(rounds):
            for name, tree, keep in (runs if k % 2 == 0 else runs[::-1]):
                done = subprocess.run([sys.executable, '-c', TIMED, path, str(repeats),
                                       '1' if keep else '0'], capture_output=True, text=True,
                                      env={**os.environ, 'PYTHONPATH': tree}, cwd=tree,
                                      check=True)
                w, c = json.loads(done.stdout)
                wall[name] = min(wall.get(name, w), w)
                cpu[name] = min(cpu.get(name, c), c)
        entry = {name: {'wall_s': round(wall[name], 3), 'cpu_s': round(cpu[name], 3),
                        'x_realtime': round(bag_seconds / wall[name], 1)} for name in wall}
        if 'baseline' in wall:
            for name in wall:
                if name != 'baseline':
                    entry[name]['wall_vs_baseline'] = round(wall[name] / wall['baseline'], 3)
                    entry[name]['cpu_vs_baseline'] = round(cpu[name] / cpu['baseline'], 3)
        out[bag_name] = entry
    return out


def speed_bags(work, minutes):
    import bench_replay
    import bench_soak
    from rosbags.rosbag2 import StoragePlugin
    from cable_vernier.config_file import load_config
    one = os.path.join(work, 'one_winch_1khz')
    bench_replay.build_bag(one, StoragePlugin.MCAP, load_config('paper29'))
    eight = os.path.join(work, 'eight_winches')
    bench_soak.build_bag(eight, minutes / 60.0, 100.0)
    return {'bench_replay_1_winch_1khz_no_truth': (one, bench_replay.DURATION),
            f'soak_8_winches_100hz_truth_{minutes:g}_min': (eight, minutes * 60.0)}


def differences(base, new):
    """Per figure, the largest difference between two reports' winches."""
    out = {}
    for key in ('samples', 'compared', 'rms', 'max', 'p99'):
        worst = 0.0
        for a, b in zip(base['winches'], new['winches']):
            if a[key] is None or b[key] is None:
                if a[key] != b[key]:
                    worst = float('inf')
                continue
            d = abs(a[key] - b[key])
            worst = max(worst, d / abs(a[key]) if key in ('rms', 'max', 'p99') and a[key]
                        else d)
        out[key + ('_relative' if key in ('rms', 'max', 'p99') else '')] = worst
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bag', help='an existing bag (default: build the soak bag)')
    parser.add_argument('--hours', type=float, default=1.0, help='of the built bag')
    parser.add_argument('--rate', type=float, default=100.0, help='of the built bag, Hz')
    parser.add_argument('--baseline', metavar='REF',
                        help='also replay with the code of this git commit (e.g. main)')
    parser.add_argument('--sample', type=float, default=0.25, help='s between RSS samples')
    parser.add_argument('--speed', action='store_true', help='also time both codes')
    parser.add_argument('--speed-minutes', type=float, default=3.0,
                        help='of the 8-winch bag timed with --speed')
    parser.add_argument('--rounds', type=int, default=3, help='--speed: alternations')
    parser.add_argument('--repeats', type=int, default=3, help='--speed: best of, per round')
    parser.add_argument('--skip-memory', action='store_true')
    args = parser.parse_args(argv)
    work = tempfile.mkdtemp(prefix='bench_replay_memory_')
    try:
        bag = args.bag
        result = {'benchmark': 'replay_memory', 'cpus': os.cpu_count(),
                  'load_average_before': [round(v, 2) for v in os.getloadavg()]}
        if bag is None and not args.skip_memory:
            import bench_soak
            bag = os.path.join(work, 'soak_bag')
            started = time.monotonic()
            bench_soak.build_bag(bag, args.hours, args.rate)
            result['build_s'] = round(time.monotonic() - started, 1)
            result.update(bag_hours=args.hours, rate_hz=args.rate)
        trees = {'current': ROOT}
        if args.baseline:
            base = os.path.join(work, 'baseline')
            os.mkdir(base)
            commit = subprocess.run(['git', '-C', ROOT, 'rev-parse', args.baseline],
                                    capture_output=True, text=True, check=True).stdout.strip()
            archive = subprocess.run(['git', '-C', ROOT, 'archive', commit, 'cable_vernier',
                                      'config'], capture_output=True, check=True).stdout
            subprocess.run(['tar', '-x', '-C', base], input=archive, check=True)
            trees = {'baseline': base, 'current': ROOT}
            result['baseline_commit'] = commit
        if args.speed:
            print('bench_replay_memory: speed', file=sys.stderr)
            result['speed'] = speed(trees, speed_bags(work, args.speed_minutes), args.rounds,
                                    args.repeats)
        if args.skip_memory:
            result['load_average_after'] = [round(v, 2) for v in os.getloadavg()]
            print(json.dumps(result, indent=2))
            return 0
        size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(bag)
                   for f in fs)
        result['bag_mb'] = round(size / 2**20, 1)
        reports = {}
        for name, tree in trees.items():
            print(f'bench_replay_memory: replaying with {name} ({tree})', file=sys.stderr)
            result[name], reports[name] = replay(tree, bag, args.sample)
            if reports[name]:
                result[name]['per_winch'] = [
                    {k: w[k] for k in ('namespace', 'samples', 'compared', 'rms', 'p99', 'max')}
                    for w in reports[name]['winches']]
        if reports.get('baseline') and reports.get('current'):
            result['figure_differences'] = differences(reports['baseline'], reports['current'])
        result['load_average_after'] = [round(v, 2) for v in os.getloadavg()]
        print(json.dumps(result, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
