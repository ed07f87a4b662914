"""Is a wrong identification ever published? The estimator's confirmation against a lying filter.

The robust identification filter declares a wrong length with probability alpha under its
model (more when the model is wrong). This benchmark wraps the real filter so that every
length it identifies is off by a given offset (Vernier steps of paper29, 0.4 m; whole marks,
2 m; ...) and counts the published samples that are wrong (|error| > max(5 sigma, 5 cm) or
> 10 cm, as in bench_safety), over lengths, offsets, strains, seeds, drum geometry known or
not; offset 0 is the honest filter (it must publish).

    .venv/bin/python bench/bench_confirmation.py [--quick] [--jobs N]

prints one JSON object: the totals, the worst rows and, per offset, how many runs published
anything (the estimator may recover the true length after refuting the wrong one).
"""
from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing
import sys
import time
from typing import Any

from cable_vernier.config_file import load_config
from cable_vernier.core.estimator import EstimatorParams, LengthEstimator
from cable_vernier.core.simulator import SimScenario, WinchSimulator
from cable_vernier.core.tracking.identify import Identification

CONFIG = load_config('paper29')
OFFSETS = (0.0, 0.4, -0.4, 0.8, -0.8, 1.2, -1.6, 2.0, -2.0, 4.0, -4.0, 6.0)


class OffsetFilter:
    """The real identification filter, but its identified length is ``offset`` off."""

    def __init__(self, real: Any, offset: float) -> None:
        self.real = real
        self.offset = offset

    def __getattr__(self, name: str) -> Any:
        return getattr(self.real, name)

    def length(self) -> float | None:
        length = self.real.length()
        return None if length is None else length + self.offset


class LyingIdentification(Identification):
    """Identification filters that lie by ``offset``."""

    offset = 0.0

    def make_filter(self, latest: float | None) -> Any:
        return OffsetFilter(super().make_filter(latest), self.offset)


class LyingEstimator(LengthEstimator):
    """A LengthEstimator whose identification filters lie by ``offset``."""

    identification_type = LyingIdentification

    def __init__(self, config, params, offset: float) -> None:
        super().__init__(config, params)
        # read when a filter is made (the first encoder sample at the earliest)
        self.identify.offset = offset


def simulate(length: float, offset: float, strain: float, known: bool, seed: int = 1,
             misread: float = 0.02) -> tuple[int, int, float, LengthEstimator]:
    """(published samples, wrong ones, worst error, the estimator) of one run."""
    # Down 8 m then up 5 m: identification, confirmation, tracking through a reversal.
    sc = SimScenario.from_mapping({
        'initial_length': length, 'rate': 200.0,
        'drum': {'coiled_at_zero': 62.0, 'path_length': 16.0},
        'sensors': {'jitter': 0.001, 'misread': misread, 'miss': 0.02},
        'strain': {'static': strain},
        'trajectory': [{'length': length - 8.0, 'speed': 0.4},
                       {'length': length - 3.0, 'speed': 0.4}]}, CONFIG)
    params = (EstimatorParams(coiled_at_zero=62.5, path_length=16.0) if known
              else EstimatorParams())
    est = LyingEstimator(CONFIG, params, offset)
    sim = WinchSimulator(CONFIG, sc, seed=seed)
    published = wrong = 0
    worst = 0.0
    for s in sim.run(max_time=200.0):
        sample = est.on_encoder(s.stamp, s.angle)
        est.on_colours(s.stamp, s.rgb)
        if sample is None:
            continue
        published += 1
        error = sample.length - s.true_length
        if abs(error) > abs(worst):
            worst = error
        wrong += abs(error) > 0.1 or abs(error) > max(5.0 * sample.sigma, 0.05)
    return published, wrong, worst, est


def run_case(length: float, offset: float, strain: float, known: bool,
             seed: int) -> dict[str, Any]:
    published, wrong, worst, est = simulate(length, offset, strain, known, seed)
    return {'length': length, 'offset': offset, 'strain': strain, 'known': known,
            'seed': seed, 'published': published, 'wrong_samples': wrong,
            'worst_error': worst, 'lost': est.counters['lost'],
            'init_restarts': est.counters['init_restarts']}


def _run(case: dict[str, Any]) -> dict[str, Any]:
    return run_case(**case)


def grid(quick: bool = False) -> list[dict[str, Any]]:
    lengths = (22.0, 40.0) if quick else (14.0, 22.0, 31.0, 40.0, 50.0)
    strains = (0.0, 0.01) if quick else (0.0, 0.003, 0.01, -0.005)
    seeds = (1,) if quick else (1, 2)
    return [{'length': length, 'offset': offset, 'strain': strain, 'known': known,
             'seed': seed}
            for length, offset, strain, known, seed in itertools.product(
                lengths, OFFSETS, strains, (True, False), seeds)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='a smaller grid')
    parser.add_argument('--jobs', type=int, default=1, help='worker processes')
    args = parser.parse_args(argv)
    cases = grid(args.quick)
    started = time.monotonic()
    rows = []
    with multiprocessing.get_context('fork').Pool(max(1, args.jobs)) as pool:
        for i, row in enumerate(pool.imap(_run, cases), 1):
            rows.append(row)
            print(f'[{i}/{len(cases)}] {row["length"]} m offset {row["offset"]:+} strain '
                  f'{row["strain"]} geometry {row["known"]} seed {row["seed"]}: '
                  f'{row["published"]} published, {row["wrong_samples"]} wrong',
                  file=sys.stderr, flush=True)
    per_offset = {}
    for offset in OFFSETS:
        these = [r for r in rows if r['offset'] == offset]
        per_offset[f'{offset:+g}'] = {
            'runs': len(these), 'runs_publishing': sum(r['published'] > 0 for r in these),
            'wrong_samples': sum(r['wrong_samples'] for r in these)}
    honest = [r for r in rows if r['offset'] == 0.0]
    out = {'configurations': len(rows),
           'published_samples': sum(r['published'] for r in rows),
           'wrong_samples': sum(r['wrong_samples'] for r in rows),
           'runs_with_wrong_samples': [r for r in rows if r['wrong_samples']][:10],
           'honest_runs_not_publishing': [r for r in honest if not r['published']],
           'per_offset': per_offset,
           'wall_time': time.monotonic() - started}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
