"""``cable-vernier optimize-sequence``: search window-unique mark colour sequences that
shorten the automatic initialization (section 5.3 elimination, clean data), against the
plain De Bruijn sequence."""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from cable_vernier.commands.common import (positive_int_arg, positive_length_arg,
                                           print_json)
from cable_vernier.commands.init_cost import float_arg, positive_float_arg
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.initialization import tables_for
from cable_vernier.core.sequence_search import Geometry, Score, search_sequence

NAME = 'optimize-sequence'
HELP = 'search colour sequences minimizing the mean identification distance'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group('design')
    g.add_argument('--marks', type=positive_int_arg, required=True, metavar='K',
                   help='number of marks (at most colors^window + window - 1)')
    g.add_argument('--colors', type=positive_int_arg, default=3, metavar='C',
                   help='number of colours (default 3)')
    g.add_argument('--window', type=positive_int_arg, default=3, metavar='N',
                   help='colours in an identifying window (default 3)')
    g.add_argument('--dc', type=positive_length_arg, required=True, metavar='M',
                   help='mark spacing, m')
    g.add_argument('--dm', type=positive_length_arg, required=True, metavar='M',
                   help='sensor spacing, m')
    g.add_argument('--height', type=positive_length_arg, metavar='M', help='mast height, m')
    g.add_argument('--sensors', type=positive_int_arg, metavar='S',
                   help='number of sensors (default floor(height/dm))')
    e = parser.add_argument_group('objective')
    e.add_argument('--rho-min', type=float_arg, default=10.0, metavar='M')
    e.add_argument('--rho-max', type=float_arg, default=50.0, metavar='M')
    e.add_argument('--step', type=positive_float_arg, default=0.01, metavar='M')
    e.add_argument('--direction', choices=('coil', 'uncoil'), default='coil')
    s = parser.add_argument_group('search')
    s.add_argument('--iterations', type=positive_int_arg, default=300, metavar='I',
                   help='annealing steps (default 300)')
    s.add_argument('--budget', type=positive_float_arg, default=math.inf, metavar='SECONDS',
                   help='stop after this wall time (default: no limit)')
    s.add_argument('--seed', type=int, default=0, metavar='S', help='random seed')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


def run(args: argparse.Namespace) -> int:
    if args.colors < 2:
        raise ConfigError('--colors', 'need at least 2 colours')
    longest = args.colors ** args.window + args.window - 1
    if args.marks > longest:
        raise ConfigError('--marks', f'at most {longest} marks have unique windows of '
                          f'{args.window} with {args.colors} colours')
    if args.marks < args.window:
        raise ConfigError('--marks', 'must be at least --window')
    if args.height is None and args.sensors is None:
        raise ConfigError('--height', 'give --height or --sensors')
    if args.rho_max < args.rho_min:
        raise ConfigError('--rho-max', 'must not be below --rho-min')
    geometry = Geometry(args.dc, args.dm, args.height, args.sensors)
    probe = geometry.config([1 + (i % args.colors) for i in range(args.marks)], args.marks)
    top = tables_for(probe).rho_max
    if args.rho_min <= 0 or args.rho_max > top:
        raise ConfigError('--rho-max', f'initial lengths must be in (0, {top:g}] m')
    count = int(math.floor((args.rho_max - args.rho_min) / args.step + 1e-9)) + 1
    lengths = args.rho_min + args.step * np.arange(count)
    started = time.monotonic()
    last = [started]

    def progress(done: int, current: Score, best: Score) -> None:
        now = time.monotonic()
        if now - last[0] >= 2.0:
            last[0] = now
            print(f'optimize-sequence: {done}/{args.iterations}, current {current.mean:.4f} m,'
                  f' best {best.mean:.4f} m, {now - started:.0f} s', file=sys.stderr)

    baseline, best, done = search_sequence(args.colors, args.window, args.marks, geometry,
                                           lengths, args.iterations, args.budget, args.seed,
                                           args.direction, progress)
    gain = baseline.mean - best.mean
    result = {'baseline': baseline.as_dict(), 'best': best.as_dict(),
              'gain': {'absolute': gain,
                       'relative': gain / baseline.mean if baseline.mean else 0.0},
              'iterations': done, 'seconds': time.monotonic() - started,
              'seed': args.seed}
    if args.json:
        print_json(result)
        return 0
    print(f'De Bruijn {result["baseline"]["sequence"]}: mean {baseline.mean:.4f} m, '
          f'max {baseline.maximum:.3f} m')
    print(f'best      {result["best"]["sequence"]}: mean {best.mean:.4f} m, '
          f'max {best.maximum:.3f} m')
    print(f'gain {gain:.4f} m ({100 * result["gain"]["relative"]:.1f} %) after {done} '
          'iterations')
    return 0
