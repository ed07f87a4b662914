"""``cable-vernier optimize``: sweep the sensor spacing dm (or the mark spacing dc), section 5.2.

dm mode (``--dc`` given): every dm of the exact grid [--dm-min, --dm-max] by --dm-step is
evaluated with eq. (4) and the candidates are ranked by ``--rank``.
dc mode (``--rho-max`` without ``--dc``): for every dc of [--dc-min, --dc-max] by
--dc-step, the best dm whose range reaches --rho-max; one candidate per dc, ranked.
"""
from __future__ import annotations

import argparse
from fractions import Fraction
import math
import sys

from cable_vernier.commands.common import (fmt, positive_int_arg, positive_length_arg,
                                           print_json)
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.events import EventTable
from cable_vernier.core.optimize import (RULES, Candidate, default_dm_range, grid, grid_count,
                                         sweep_dc, sweep_dm)

NAME = 'optimize'
HELP = 'rank sensor spacings dm (or mark spacings dc) by their Δrho statistics (sec. 5.2)'
MAX_GRID = 2_000_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group('winch')
    g.add_argument('--config', metavar='FILE',
                   help='take --dc, --marks and --height from this winch YAML (e.g. paper29)')
    g.add_argument('--dc', type=positive_length_arg, metavar='M',
                   help='mark spacing, m (omit with --rho-max to sweep dc)')
    g.add_argument('--marks', type=positive_int_arg, metavar='K', help='number of marks')
    g.add_argument('--height', type=positive_length_arg, metavar='M', help='mast height, m')
    g.add_argument('--sensors', type=positive_int_arg, metavar='S',
                   help='fixed sensor count (default floor(height/dm) for each dm)')
    s = parser.add_argument_group('dm sweep')
    s.add_argument('--dm-min', type=positive_length_arg, metavar='M',
                   help='default: just above height/(S+1) with --sensors, else '
                   'height/(max-sensors+1)')
    s.add_argument('--dm-max', type=positive_length_arg, metavar='M',
                   help='default: height/S with --sensors, else height/2')
    s.add_argument('--dm-step', type=positive_length_arg, default=Fraction(1, 100), metavar='M',
                   help='default 0.01 (sensor positioning accuracy of about 5 mm)')
    s.add_argument('--max-sensors', type=positive_int_arg, default=15, metavar='S',
                   help='largest sensor count of the default dm range (default 15)')
    d = parser.add_argument_group('dc sweep (give --rho-max and no --dc)')
    d.add_argument('--rho-max', type=positive_length_arg, metavar='M',
                   help='cable range the winch must measure (rho_max >= this), m')
    d.add_argument('--dc-min', type=positive_length_arg, metavar='M',
                   help='default (rho-max - height)/(marks - 1)')
    d.add_argument('--dc-max', type=positive_length_arg, metavar='M',
                   help='default rho-max/(marks - 1)')
    d.add_argument('--dc-step', type=positive_length_arg, default=Fraction(1, 100),
                   metavar='M', help='default 0.01')
    o = parser.add_argument_group('output')
    o.add_argument('--rank', choices=RULES, default='travel',
                   help='ranking rule (default travel: mean cable travel since the last '
                   'event; see doc/design_toolkit.md)')
    o.add_argument('--top', type=positive_int_arg, default=10, metavar='N',
                   help='candidates to list (default 10)')
    o.add_argument('--plot', metavar='FILE',
                   help='write mean and variance of Δrho against dm as PNG (dm mode)')
    o.add_argument('--json', action='store_true', help='machine-readable output')


def round_up(value: Fraction, step: Fraction) -> Fraction:
    return Fraction(math.ceil(value / step)) * step


def winch_from_args(args: argparse.Namespace) -> None:
    """Fill --dc/--marks/--height from --config when asked; check what is required."""
    if args.config:
        from cable_vernier.config_file import load_config
        config = load_config(args.config)
        if args.dc is None and args.rho_max is None:
            args.dc = config.cable.mark_spacing
        if args.marks is None:
            args.marks = config.cable.marks
        if args.height is None:
            args.height = config.mast.height
    for name in ('marks', 'height'):
        if getattr(args, name) is None:
            raise ConfigError(f'--{name}', 'required (or give --config)')
    if args.dc is None and args.rho_max is None:
        raise ConfigError('--dc', 'required, or give --rho-max to sweep dc')


def dm_range(args: argparse.Namespace) -> tuple[Fraction, Fraction, Fraction]:
    step = args.dm_step
    if args.sensors is not None and args.sensors * step > args.height:
        raise ConfigError('--sensors', f'{args.sensors} sensors do not fit in a '
                          f'{fmt(float(args.height))} m mast')
    low, high = default_dm_range(args.height, args.sensors, step, args.max_sensors)
    low = args.dm_min if args.dm_min is not None else max(low, step)
    high = args.dm_max if args.dm_max is not None else high
    if high > args.height:
        raise ConfigError('--dm-max', f'{fmt(float(high))} exceeds the mast height '
                          f'{fmt(float(args.height))}')
    if args.sensors is not None and low * args.sensors > args.height:
        raise ConfigError('--dm-min', f'{args.sensors} sensors every {fmt(float(low))} m do '
                          f'not fit in a {fmt(float(args.height))} m mast')
    if low > high:
        raise ConfigError('--dm-min', f'{fmt(float(low))} is above --dm-max '
                          f'{fmt(float(high))}')
    if grid_count(low, high, step) > MAX_GRID:
        raise ConfigError('--dm-step', f'more than {MAX_GRID} dm values; use a coarser step')
    return low, high, step


def candidate_dict(c: Candidate, marks: int, with_deltas: bool = True) -> dict:
    out = c.to_dict()
    if with_deltas:
        table = EventTable(marks, c.dc, c.dm, c.sensors)
        out['delta_rho'] = [{'value': float(d.value), 'count': d.count}
                            for d in table.deltas()]
    return out


def print_candidates(candidates: list[Candidate], with_dc: bool = False) -> None:
    head = f'{"#":>3} ' + (f'{"dc":>7} ' if with_dc else '') + (
        f'{"dm":>7} {"sensors":>7} {"rho_max":>8} {"events":>6} {"min Δρ":>8} '
        f'{"×":>4} {"mean":>8} {"variance":>9} {"travel":>7}')
    print(head)
    for n, c in enumerate(candidates, 1):
        print(f'{n:>3} ' + (f'{fmt(float(c.dc)):>7} ' if with_dc else '')
              + f'{fmt(float(c.dm)):>7} {c.sensors:>7} {fmt(float(c.rho_max)):>8} '
              f'{c.distinct:>6} {fmt(float(c.min_delta)):>8} {c.min_count:>4} '
              f'{c.mean:>8.5f} {c.variance:>9.5f} {c.travel:>7.4f}')


def progress_printer(label: str):
    state = {'last': -1}

    def report(done: int, total: int) -> None:
        tenth = done * 10 // max(total, 1)
        if tenth != state['last']:
            state['last'] = tenth
            print(f'{label}: {done}/{total}', file=sys.stderr, flush=True)
    return report


def run_dc_mode(args: argparse.Namespace) -> int:
    if args.plot:
        raise ConfigError('--plot', 'only in dm mode (give --dc)')
    if args.marks < 2:
        raise ConfigError('--marks', 'a dc sweep needs at least 2 marks')
    step = args.dc_step
    low = args.dc_min if args.dc_min is not None else max(
        step, round_up((args.rho_max - args.height) / (args.marks - 1), step))
    high = args.dc_max if args.dc_max is not None else round_up(
        args.rho_max / (args.marks - 1), step)
    if low > high:
        raise ConfigError('--dc-min', f'{fmt(float(low))} is above --dc-max {fmt(float(high))}')
    if grid_count(low, high, step) > 10_000:
        raise ConfigError('--dc-step', 'more than 10000 dc values; use a coarser step')
    dm_low, dm_high, dm_step = dm_range(args)
    dcs = grid(low, high, step)
    ranked = sweep_dc(args.marks, args.height, args.rho_max, dcs, dm_low, dm_high, dm_step,
                      args.sensors, args.rank,
                      progress=progress_printer('optimize: dc') if len(dcs) > 20 else None)
    top = ranked[:args.top]
    result = {
        'mode': 'dc', 'marks': args.marks, 'height': float(args.height),
        'rho_target': float(args.rho_max), 'rule': args.rank,
        'sweep': {'dc_min': float(low), 'dc_max': float(high), 'dc_step': float(step),
                  'dm_min': float(dm_low), 'dm_max': float(dm_high),
                  'dm_step': float(dm_step), 'dc_values': len(dcs)},
        'candidates': [candidate_dict(c, args.marks) for c in top],
    }
    if args.json:
        print_json(result)
        return 0
    print(f'dc sweep {fmt(float(low))}..{fmt(float(high))} by {fmt(float(step))} m '
          f'({len(dcs)} values), {args.marks} marks, h {fmt(float(args.height))} m, '
          f'range >= {fmt(float(args.rho_max))} m; for each dc the best dm in '
          f'{fmt(float(dm_low))}..{fmt(float(dm_high))} by {fmt(float(dm_step))}, '
          f'ranked by {args.rank}')
    if not top:
        print('no geometry reaches that range; raise --dc-max or --marks')
        return 1
    print_candidates(top, with_dc=True)
    return 0


def run(args: argparse.Namespace) -> int:
    winch_from_args(args)
    if args.dc is None:
        return run_dc_mode(args)
    low, high, step = dm_range(args)
    try:
        sweep = sweep_dm(args.dc, args.marks, args.height, low, high, step, args.sensors)
    except ValueError as exc:
        raise ConfigError('--dm-min', str(exc)) from None
    order = sweep.order(args.rank)
    if args.rho_max is not None:
        order = order[sweep.rho_max[order] >= math.ceil(args.rho_max * sweep.scale)]
    top = [sweep.candidate(int(i)) for i in order[:args.top]]
    per_count = sweep.best_per_sensor_count(args.rank) if args.sensors is None else []
    result = {
        'mode': 'dm', 'dc': float(args.dc), 'marks': args.marks, 'height': float(args.height),
        'rule': args.rank,
        'sweep': {'dm_min': float(low), 'dm_max': float(high), 'dm_step': float(step),
                  'values': len(sweep)},
        'candidates': [candidate_dict(c, args.marks) for c in top],
        'best_per_sensor_count': [candidate_dict(c, args.marks, False) for c in per_count],
    }
    if args.plot:
        from cable_vernier.plots import plot_mean_variance
        result['plot'] = plot_mean_variance(sweep, args.plot, highlight=[top[0].dm] if top
                                            else ())
    if args.json:
        print_json(result)
        return 0
    print(f'dm sweep {fmt(float(low))}..{fmt(float(high))} by {fmt(float(step))} m '
          f'({len(sweep)} values), dc {fmt(float(args.dc))} m, {args.marks} marks, '
          f'h {fmt(float(args.height))} m, ranked by {args.rank}')
    if args.rho_max is not None:
        print(f'only geometries with rho_max >= {fmt(float(args.rho_max))} m')
    print_candidates(top)
    if per_count:
        print('best dm for each sensor count:')
        print_candidates(per_count)
    if args.plot:
        print(f'plot: {result["plot"]}')
    return 0
