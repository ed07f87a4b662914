#!/usr/bin/env python3
"""The estimator on bags of an independent winch model (test/independent/, doc/independent.md):
for each variant and seed, simulate, write the bag with the official mcap writer, replay it
with `cable-vernier replay`, and print the figures as JSON.

    PYTHONPATH=$PWD .venv/bin/python bench/bench_independent.py --seeds 3
    PYTHONPATH=$PWD .venv/bin/python bench/bench_independent.py --variants plain_given --seeds 1

Figures per run (m, s): max / rms of |length - truth| from the identification on,
initialized_at, first_crossing_max and recrossing_max (each layer-change crossing's max
error until the next crossing, at most 10 s; `crossings` lists every one with its physical
bound |dr| / r x the travel to the next event), wrong_samples (over 5 cm), settled_travel
(cable travelled from the identification to the last error over 5 mm), gaps in the lengths,
sensor_reports (every non-ok sensor state on /diagnostics), lost, layer_geometry.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))

from independent.evaluate import evaluate  # noqa: E402
from independent.scenarios import VARIANTS  # noqa: E402


def summary(rows: list[dict]) -> dict:
    def worst(key: str):
        values = [r[key] for r in rows if r.get(key) is not None]
        return max(values) if values else None
    keys = ('max', 'rms', 'first_crossing_max', 'recrossing_max', 'initialized_at',
            'init_travel', 'wrong_samples', 'settled_travel', 'sensor_failures', 'lost')
    return {key: worst(key) for key in keys}


def mm(value) -> str:
    return '' if value is None else f'{value * 1e3:.1f}'


def markdown(result: dict) -> str:
    """One row per run: the figures of doc/independent.md."""
    lines = ['| variant | seed | max mm | RMS mm | init s (m) | first crossings mm (bound) '
             '| re-crossings max mm | > 5 mm after (m) | sensors reported | lost |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for name, block in result['variants'].items():
        for r in block['runs']:
            firsts = ', '.join(f'{mm(c["max"])} ({mm(c["bound"])})'
                               for c in r.get('crossings', []) if c['nth'] == 0)
            sensors = sorted({f'{k} {v}' for _, k, v in r.get('sensor_reports', [])})
            lines.append(
                f'| {name} | {r["seed"]} | {mm(r.get("max"))} | {mm(r.get("rms"))} '
                f'| {r["initialized_at"]:.1f} ({r.get("init_travel", 0):.1f}) | {firsts} '
                f'| {mm(r.get("recrossing_max"))} | {r.get("settled_travel", 0):.1f} '
                f'| {", ".join(sensors) or "none"} | {r.get("lost")} |')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--variants', default=','.join(VARIANTS),
                        help='comma-separated, from: ' + ', '.join(VARIANTS))
    parser.add_argument('--seeds', type=int, default=3)
    parser.add_argument('--rate', type=float, default=400.0, help='sample rate, Hz')
    parser.add_argument('--keep', default='', help='folder to keep the bags in')
    parser.add_argument('--brief', action='store_true', help='leave out the crossing rows')
    parser.add_argument('--markdown', default='',
                        help='a JSON output of this bench: print it as a table, run nothing')
    args = parser.parse_args(argv)
    if args.markdown:
        print(markdown(json.loads(Path(args.markdown).read_text())))
        return 0
    names = [n for n in args.variants.split(',') if n]
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        parser.error(f'--variants: unknown {unknown}')
    result: dict = {'rate': args.rate, 'seeds': args.seeds, 'variants': {}}
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(args.keep or scratch)
        for name in names:
            rows = []
            for seed in range(args.seeds):
                row = evaluate(VARIANTS[name], seed, folder, rate=args.rate)
                if args.brief:
                    row.pop('crossings', None)
                rows.append(row)
                print(f'{name} seed {seed}: max {row.get("max")}, rms {row.get("rms")}',
                      file=sys.stderr)
            result['variants'][name] = {'worst': summary(rows), 'runs': rows}
    print(json.dumps(result, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
