"""``cable-vernier init-cost``: how much cable must move before a filter identifies the
length, over a grid of initial lengths (the paper's Fig. 4 and section 5.3 figures)."""
from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import sys
import time
from typing import Any

import numpy as np

from cable_vernier.commands.common import (add_geometry_arguments, geometry_from_args,
                                           positive_int_arg, print_json, probability_arg)
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.initialization import (METHODS, RobustParams, StreamNoise,
                                               TrialResult, evaluate, summarize)

NAME = 'init-cost'
HELP = 'cable moved until automatic initialization identifies the length (Fig. 4)'


def float_arg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be finite: {text!r}')
    return value


def positive_float_arg(text: str) -> float:
    value = float_arg(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be positive: {text!r}')
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_geometry_arguments(parser, marks='sequence')
    g = parser.add_argument_group('evaluation grid')
    g.add_argument('--rho-min', type=float_arg, default=10.0, metavar='M',
                   help='smallest initial length (default 10)')
    g.add_argument('--rho-max', type=float_arg, default=50.0, metavar='M',
                   help='largest initial length (default 50)')
    g.add_argument('--step', type=positive_float_arg, default=0.01, metavar='M',
                   help='step of the initial lengths (default 0.01)')
    g.add_argument('--method', choices=METHODS, default='elimination',
                   help='filter (default elimination)')
    g.add_argument('--direction', choices=('coil', 'uncoil'), default='coil',
                   help='motion during initialization (default coil)')
    g.add_argument('--max-travel', type=positive_float_arg, default=10.0, metavar='M',
                   help='travel limit: not identified by then = unidentified (default 10)')
    g.add_argument('--trials', type=positive_int_arg, default=1, metavar='N',
                   help='noise seeds per initial length: seeds S..S+N-1 (default 1)')
    g.add_argument('--seed', type=int, default=0, metavar='S', help='first seed (default 0)')
    g.add_argument('--jobs', type=positive_int_arg, default=1, metavar='J',
                   help='worker processes (default 1)')
    d = parser.add_argument_group('simulated data errors')
    d.add_argument('--misread', type=probability_arg, default=0.0, metavar='P',
                   help='probability that a detection reports another colour')
    d.add_argument('--miss', type=probability_arg, default=0.0, metavar='P',
                   help='probability that a passing mark is not detected')
    d.add_argument('--spurious', type=probability_arg, default=0.0, metavar='P',
                   help='fraction of detections that are not marks')
    d.add_argument('--jitter', type=float_arg, default=0.0, metavar='M',
                   help='standard deviation of a detection position, m (default 0)')
    d.add_argument('--odometry-error', type=float_arg, default=0.0, metavar='REL',
                   help='standard deviation of the odometry scale error (default 0)')
    m = parser.add_argument_group('robust filter model (defaults: the data rates)')
    m.add_argument('--model-misread', type=probability_arg, metavar='P')
    m.add_argument('--model-miss', type=probability_arg, metavar='P')
    m.add_argument('--model-spurious', type=probability_arg, metavar='P')
    m.add_argument('--model-odometry', type=float_arg, default=0.01, metavar='REL',
                   help='relative odometry uncertainty of the model (default 0.01)')
    m.add_argument('--alpha', type=probability_arg, default=1e-6, metavar='A',
                   help='declare when posterior >= 1 - A (default 1e-6)')
    m.add_argument('--alphas', metavar='A1,A2,...',
                   help='trade-off curve: evaluate each alpha (robust only); --json prints '
                        'a list of {"alpha", ...summary}, --plot draws distance against '
                        'alpha')
    m.add_argument('--prior-offset', type=float_arg, metavar='D',
                   help='warm start: prior length = true initial length + D')
    m.add_argument('--prior-sigma', type=positive_float_arg, metavar='S',
                   help='warm start: prior standard deviation, m')
    m.add_argument('--prior-outlier', type=probability_arg, default=0.01, metavar='P',
                   help='warm start: probability that the prior is wrong, the weight of the '
                        'uniform part of the prior (default 0.01); smaller trusts the prior '
                        'more: faster with a good prior, wrong lengths with a bad one')
    m.add_argument('--prior-confirm', type=probability_arg, default=1e-4, metavar='P',
                   help='warm start: wrong-declaration budget given a wrong prior: the '
                        'events alone must also give the declared hypothesis 1 - P '
                        '(default 1e-4); 1 turns the check off (mixture posterior only)')
    m.add_argument('--known-range', action='store_true',
                   help='tell the robust filter the initial length is in '
                        '[--rho-min, --rho-max] (default: only the physical range)')
    parser.add_argument('--json', action='store_true', help='machine-readable output')
    parser.add_argument('--plot', metavar='FILE', help='write the Fig. 4 plot (PNG)')


def filter_params(args: argparse.Namespace) -> dict[str, Any]:
    if args.method != 'robust':
        for name in ('model_misread', 'model_miss', 'model_spurious', 'prior_offset',
                     'prior_sigma'):
            if getattr(args, name) is not None:
                raise ConfigError('--' + name.replace('_', '-'), 'only used by --method robust')
        return {}
    if (args.prior_offset is None) != (args.prior_sigma is None):
        raise ConfigError('--prior-sigma', 'give both --prior-offset and --prior-sigma')
    if not 0 < args.alpha < 1:
        raise ConfigError('--alpha', 'must be in (0, 1)')
    params: dict[str, Any] = {
        'misread': args.model_misread if args.model_misread is not None else args.misread,
        'miss': args.model_miss if args.model_miss is not None else args.miss,
        'spurious': args.model_spurious if args.model_spurious is not None else args.spurious,
        'odometry_sigma_rel': args.model_odometry,
        'alpha': args.alpha,
    }
    for name in ('misread', 'miss', 'spurious'):
        if params[name] >= 1:
            raise ConfigError(f'--model-{name}', 'must be below 1')
    if args.known_range:
        params['length_min'] = args.rho_min
        params['length_max'] = args.rho_max
    if args.prior_offset is not None:
        # A placeholder prior: evaluate() moves it to each true length + offset.
        params['prior_length'] = 0.0
        params['prior_sigma'] = args.prior_sigma
        params['prior_outlier'] = args.prior_outlier
        params['prior_confirm'] = args.prior_confirm if args.prior_confirm < 1 else None
    RobustParams(**params)
    return params


def grid(args: argparse.Namespace) -> np.ndarray:
    if args.rho_max < args.rho_min:
        raise ConfigError('--rho-max', 'must not be below --rho-min')
    count = int(math.floor((args.rho_max - args.rho_min) / args.step + 1e-9)) + 1
    if count > 1_000_000:
        raise ConfigError('--step', f'{count} initial lengths is too many')
    return args.rho_min + args.step * np.arange(count)


def check_range(config: WinchConfig, lengths: np.ndarray) -> None:
    from cable_vernier.core.initialization import tables_for
    top = tables_for(config).rho_max
    if lengths[0] <= 0 or lengths[-1] > top:
        raise ConfigError('--rho-max', f'initial lengths must be in (0, {top:g}] m for this '
                          'winch (fully paid out)')


WORK: dict[str, Any] = {}


def work(task: tuple[int, list[int]]) -> list[TrialResult]:
    seed, chunk = task
    kwargs = dict(WORK['kwargs'], seeds=[seed])
    return evaluate(WORK['config'], WORK['method'], WORK['lengths'], indices=chunk,
                    **kwargs)


def parse_alphas(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise ConfigError('--alphas', f'not a list of numbers: {text!r}') from None
    if not values or not all(0 < v < 1 for v in values):
        raise ConfigError('--alphas', 'each alpha must be in (0, 1)')
    return values


def run(args: argparse.Namespace) -> int:
    alphas = parse_alphas(args.alphas)
    if alphas is not None:
        if args.method != 'robust':
            raise ConfigError('--alphas', 'only used by --method robust')
        return run_curve(args, alphas)
    return run_one(args)


def run_curve(args: argparse.Namespace, alphas: list[float]) -> int:
    rows = []
    plot, as_json = args.plot, args.json
    args.plot, args.json = None, True
    for alpha in alphas:
        args.alpha = alpha
        summary = evaluate_args(args)[0]
        rows.append(dict(alpha=alpha, **summary))
        print(f'init-cost: alpha {alpha:g}: mean {summary["distance"]["mean"]:.4f} m, '
              f'wrong {summary["wrong"]}', file=sys.stderr)
    if plot:
        from cable_vernier.plots_init import plot_tradeoff
        plot_tradeoff(alphas, [r['distance']['mean'] for r in rows],
                      [r['identified'] / r['trials'] for r in rows], plot,
                      'robust filter: travel against alpha')
    if as_json:
        print_json(rows)
        return 0
    print(f'{"alpha":>10} {"mean m":>8} {"max m":>7} {"identified":>10} {"wrong":>6}')
    for r in rows:
        print(f'{r["alpha"]:>10g} {r["distance"]["mean"]:>8.4f} {r["distance"]["max"]:>7.3f} '
              f'{r["identified"]:>10} {r["wrong"]:>6}')
    return 0


def run_one(args: argparse.Namespace) -> int:
    summary, results, config = evaluate_args(args)
    if args.plot:
        from cable_vernier.plots_init import plot_fig4
        title = (f'{args.method}: {config.cable.marks} marks, {config.mast.sensors} sensors, '
                 f'dc {float(config.cable.mark_spacing):g}, '
                 f'dm {float(config.mast.sensor_spacing):g}, {args.direction}')
        plot_fig4(results, args.plot, title)
    if args.json:
        print_json(summary)
        return 0
    d, e = summary['distance'], summary['events']
    print(f'{args.method}, {config.cable.marks} marks, {config.mast.sensors} sensors, '
          f'{summary["trials"]} trials from {args.rho_min:g} to {args.rho_max:g} m')
    print(f'identified {summary["identified"]}, wrong {summary["wrong"]}, unidentified '
          f'{summary["unidentified"]}')
    print(f'distance mean {d["mean"]:.4f} m, variance {d["variance"]:.4f}, min {d["min"]:.3f},'
          f' max {d["max"]:.3f}; events mean {e["mean"]:.2f}, max {e["max"]:g}')
    return 0


def evaluate_args(args: argparse.Namespace) -> tuple[dict, list[TrialResult], WinchConfig]:
    config = geometry_from_args(args)
    lengths = grid(args)
    check_range(config, lengths)
    params = filter_params(args)
    for name in ('jitter', 'odometry_error'):
        if getattr(args, name) < 0:
            raise ConfigError('--' + name.replace('_', '-'), 'must not be negative')
    noise = StreamNoise(args.misread, args.miss, args.spurious, args.jitter,
                        args.odometry_error)
    seeds = list(range(args.seed, args.seed + args.trials))
    kwargs = dict(direction=args.direction, noise=noise, seeds=seeds,
                  max_travel=args.max_travel, params=params,
                  prior_offset=args.prior_offset, prior_sigma=args.prior_sigma)
    total = lengths.size * len(seeds)
    started = time.monotonic()
    last_report = [started]

    def report(done: int) -> None:
        now = time.monotonic()
        if now - last_report[0] >= 2.0 or done == total:
            last_report[0] = now
            print(f'init-cost: {done}/{total} trials, {now - started:.0f} s',
                  file=sys.stderr)

    results: list[TrialResult] = []
    if args.jobs > 1 and total > 200:
        WORK.update(config=config, method=args.method, lengths=lengths, kwargs=kwargs)
        size = max(20, lengths.size // (8 * args.jobs))
        # Seed-major like a single process; imap keeps the order.
        tasks = [(seed, list(range(i, min(i + size, lengths.size))))
                 for seed in seeds for i in range(0, lengths.size, size)]
        ctx = multiprocessing.get_context('fork' if os.name == 'posix' else 'spawn')
        with ctx.Pool(args.jobs) as pool:
            for part in pool.imap(work, tasks):
                results.extend(part)
                report(len(results))
    else:
        results = evaluate(config, args.method, lengths,
                           progress=lambda done, _total: report(done), **kwargs)
    return summarize(results).as_dict(), results, config
