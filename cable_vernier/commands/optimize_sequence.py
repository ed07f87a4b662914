"""``cable-vernier optimize-sequence``: search window-unique mark colour sequences that
shorten the automatic initialization, against the plain De Bruijn sequence (or the sequence
of a ``--config`` winch): section 5.3 elimination on clean data, or the robust filter's
whole-mark-shift evidence with noisy sensors (``--objective noisy``)."""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from cable_vernier.commands.common import (positive_int_arg, positive_length_arg,
                                           print_json)
from cable_vernier.commands.init_cost import float_arg, positive_float_arg, probability_arg
from cable_vernier.config_file import load_config
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.initialization import tables_for
from cable_vernier.core.sequence_search import (OBJECTIVES, Geometry, Objective, Score,
                                                search_sequence)

NAME = 'optimize-sequence'
HELP = 'search colour sequences minimizing the mean identification distance'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group('design (--config, or the values by hand)')
    g.add_argument('--config', metavar='FILE',
                   help='winch YAML (path or name in config/): mast, spacing, palette and '
                        'the sequence to start from; its colours 1..C are searched')
    g.add_argument('--marks', type=positive_int_arg, metavar='K',
                   help="number of marks (at most colors^window + window - 1; default the "
                        "--config file's)")
    g.add_argument('--colors', type=positive_int_arg, metavar='C',
                   help="number of colours (default 3, or those of the --config sequence)")
    g.add_argument('--window', type=positive_int_arg, metavar='N',
                   help="colours in an identifying window (default 3, or the file's)")
    g.add_argument('--dc', type=positive_length_arg, metavar='M', help='mark spacing, m')
    g.add_argument('--dm', type=positive_length_arg, metavar='M', help='sensor spacing, m')
    g.add_argument('--height', type=positive_length_arg, metavar='M', help='mast height, m')
    g.add_argument('--sensors', type=positive_int_arg, metavar='S',
                   help='number of sensors (default floor(height/dm))')
    e = parser.add_argument_group('objective')
    e.add_argument('--objective', choices=OBJECTIVES, default='elimination',
                   help='elimination: mean distance of section 5.3 on clean data (exact); '
                        'noisy: mean distance until the whole-mark shifts of the truth hold '
                        'less than --alpha, with misreads and misses drawn (what limits the '
                        'robust filter on noisy sensors; check with init-cost)')
    e.add_argument('--rho-min', type=float_arg, default=10.0, metavar='M')
    e.add_argument('--rho-max', type=float_arg, default=50.0, metavar='M')
    e.add_argument('--step', type=positive_float_arg, default=0.01, metavar='M')
    e.add_argument('--direction', choices=('coil', 'uncoil'), default='coil')
    defaults = Objective('noisy')
    e.add_argument('--misread', type=probability_arg, default=defaults.misread, metavar='P',
                   help=f'noisy: misread rate (default {defaults.misread})')
    e.add_argument('--miss', type=probability_arg, default=defaults.miss, metavar='P',
                   help=f'noisy: miss rate (default {defaults.miss})')
    e.add_argument('--spurious', type=probability_arg, default=defaults.spurious,
                   metavar='P', help=f'noisy: spurious rate (default {defaults.spurious})')
    e.add_argument('--alpha', type=probability_arg, default=defaults.alpha, metavar='A',
                   help=f'noisy: declaration level (default {defaults.alpha:g})')
    e.add_argument('--max-travel', type=positive_float_arg, default=defaults.max_travel,
                   metavar='M', help=f'noisy: travel limit (default {defaults.max_travel:g})')
    e.add_argument('--draws', type=int, default=defaults.draws, metavar='D',
                   help=f'noisy: noise draws per interval, the same for every sequence '
                        f'(default {defaults.draws}; 0 = expected evidence, faster, rougher)')
    s = parser.add_argument_group('search')
    s.add_argument('--iterations', type=positive_int_arg, default=300, metavar='I',
                   help='annealing steps (default 300)')
    s.add_argument('--temperature', type=positive_float_arg, default=0.02, metavar='T',
                   help='initial annealing temperature as a fraction of the baseline mean, '
                        'falling linearly to 0 (default 0.02)')
    s.add_argument('--budget', type=positive_float_arg, default=math.inf, metavar='SECONDS',
                   help='stop after this wall time (default: no limit)')
    s.add_argument('--seed', type=int, default=0, metavar='S',
                   help='random seed of the search and of the noise draws')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


def design_from_args(args: argparse.Namespace) -> tuple[Geometry, int, int, int, tuple | None]:
    """(geometry, colours, window, marks, start sequence or None for De Bruijn)."""
    if args.config:
        for name in ('dc', 'dm', 'height', 'sensors'):
            if getattr(args, name) is not None:
                raise ConfigError(f'--{name}', 'give either --config or the geometry, not both')
        base = load_config(args.config)
        sequence = base.cable.sequence
        colours = args.colors if args.colors is not None else len(set(sequence))
        ids = {c.id for c in base.palette}
        missing = sorted(set(range(1, colours + 1)) - ids)
        if missing:
            raise ConfigError('--colors', f'colour ids {missing} are not in the palette of '
                              f'{args.config} (ids {sorted(ids)})')
        window = args.window if args.window is not None else base.cable.window
        marks = args.marks if args.marks is not None else base.cable.marks
        keep = (marks == len(sequence) and window == base.cable.window
                and max(sequence) <= colours)
        return Geometry(base=base), colours, window, marks, sequence if keep else None
    if args.marks is None:
        raise ConfigError('--marks', 'required without --config')
    for name in ('dc', 'dm'):
        if getattr(args, name) is None:
            raise ConfigError(f'--{name}', 'required without --config')
    if args.height is None and args.sensors is None:
        raise ConfigError('--height', 'give --height or --sensors')
    colours = 3 if args.colors is None else args.colors
    window = 3 if args.window is None else args.window
    return (Geometry(args.dc, args.dm, args.height, args.sensors), colours, window,
            args.marks, None)


def run(args: argparse.Namespace) -> int:
    geometry, colours, window, marks, start = design_from_args(args)
    if colours < 2:
        raise ConfigError('--colors', 'need at least 2 colours')
    longest = colours ** window + window - 1
    if marks > longest:
        raise ConfigError('--marks', f'at most {longest} marks have unique windows of '
                          f'{window} with {colours} colours')
    if marks < window:
        raise ConfigError('--marks', 'must be at least --window')
    if args.rho_max < args.rho_min:
        raise ConfigError('--rho-max', 'must not be below --rho-min')
    if args.draws < 0:
        raise ConfigError('--draws', 'must be >= 0')
    if not 0 < args.alpha < 1:
        raise ConfigError('--alpha', 'must be in (0, 1)')
    objective = Objective(args.objective, args.misread, args.miss, args.spurious, args.alpha,
                          args.max_travel, args.draws, args.seed)
    probe = geometry.config(start if start is not None
                            else [1 + (i % colours) for i in range(marks)],
                            window if start is not None else marks)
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

    baseline, best, done = search_sequence(colours, window, marks, geometry, lengths,
                                           args.iterations, args.budget, args.seed,
                                           args.direction, progress, objective, start,
                                           args.temperature)
    gain = baseline.mean - best.mean
    result = {'baseline': baseline.as_dict(), 'best': best.as_dict(),
              'gain': {'absolute': gain,
                       'relative': gain / baseline.mean if baseline.mean else 0.0},
              'objective': args.objective, 'iterations': done,
              'seconds': time.monotonic() - started, 'seed': args.seed}
    if args.json:
        print_json(result)
        return 0
    label = 'start    ' if start is not None else 'De Bruijn'
    print(f'{label} {result["baseline"]["sequence"]}: mean {baseline.mean:.4f} m, '
          f'max {baseline.maximum:.3f} m')
    print(f'best      {result["best"]["sequence"]}: mean {best.mean:.4f} m, '
          f'max {best.maximum:.3f} m')
    print(f'gain {gain:.4f} m ({100 * result["gain"]["relative"]:.1f} %) after {done} '
          'iterations')
    return 0
