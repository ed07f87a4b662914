"""``cable-vernier report``: the design report of one winch (the project's main job for now).

Sections: the winch, its event table (eq. 4), the Farey prediction against the table
(section 5.1), the best sensor spacings with the same sensor count and the best per sensor
count (section 5.2), the best mark spacing for the same cable range, the colour/window
choice (section 3), and the PNG figures (Fig. 2 and Fig. 3 of the paper) written to --out.
"""
from __future__ import annotations

import argparse
from fractions import Fraction
import math
import os
import sys
import time

from cable_vernier.calibration_file import read_calibration
from cable_vernier.commands.calibrate import print_offsets
from cable_vernier.commands.common import fmt, print_json
from cable_vernier.config_file import load_config
from cable_vernier.core.config import WinchConfig
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.events import EventTable
from cable_vernier.core.farey import check_prediction, farey_neighbours, farey_steps
from cable_vernier.core.optimize import (Candidate, default_dm_range, grid, sweep_dc,
                                         sweep_dm, vernier_ratios)
from cable_vernier.core.sequences import format_sequence

NAME = 'report'
HELP = 'design report of a winch: events, Farey check, best dm/dc, colours, figures'
GRID = Fraction(1, 100)   # the design grid: sensors and marks placed to the centimetre


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', default='paper29', metavar='FILE',
                        help='winch YAML (a path, or a name in config/; default paper29)')
    parser.add_argument('--out', default=os.path.join('out', 'report'), metavar='DIR',
                        help='directory for the PNG figures (default out/report)')
    parser.add_argument('--max-sensors', type=int, default=15, metavar='S',
                        help='largest sensor count compared (default 15)')
    parser.add_argument('--no-plots', action='store_true', help='do not write the figures')
    parser.add_argument('--calibration', metavar='FILE', help='also show the mast and cable '
                        'as built: a calibration file of cable-vernier calibrate')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


class Progress:
    def __init__(self) -> None:
        self.start = time.perf_counter()

    def __call__(self, message: str) -> None:
        print(f'report: [{time.perf_counter() - self.start:5.2f} s] {message}',
              file=sys.stderr, flush=True)


def fraction_gcd(a: Fraction, b: Fraction) -> Fraction:
    return Fraction(math.gcd(a.numerator * b.denominator, b.numerator * a.denominator),
                    a.denominator * b.denominator)


def cand(c: Candidate) -> dict:
    return c.to_dict()


def colour_options(marks: int, max_colours: int = 5) -> list[dict]:
    """For k colours, the smallest window n with k^n + n - 1 >= marks (section 3)."""
    out = []
    for k in range(2, max_colours + 1):
        n = 1
        while k ** n + n - 1 < marks:
            n += 1
        out.append({'colours': k, 'window': n, 'max_marks': k ** n + n - 1})
    return out


def winch_dict(config: WinchConfig) -> dict:
    cable, mast = config.cable, config.mast
    total = mast.sensors * mast.sensor_spacing + (cable.marks - 1) * cable.mark_spacing \
        + cable.dead_length
    counts = {c.id: cable.sequence.count(c.id) for c in config.palette}
    return {
        'name': config.name, 'marks': cable.marks, 'dc': float(cable.mark_spacing),
        'dm': float(mast.sensor_spacing), 'height': float(mast.height),
        'sensors': mast.sensors, 'dead_length': float(cable.dead_length),
        'window': cable.window, 'sequence': format_sequence(cable.sequence),
        'total_cable_length': float(total),
        'palette': [{'id': c.id, 'name': c.name, 'rgb': list(c.rgb), 'marks': counts[c.id]}
                    for c in config.palette],
    }


def build_report(config: WinchConfig, out_dir: str | None, max_sensors: int,
                 progress: Progress) -> dict:
    dc, dm = config.cable.mark_spacing, config.mast.sensor_spacing
    h, sensors, marks = config.mast.height, config.mast.sensors, config.cable.marks
    progress(f'event table: {marks} marks x {sensors} sensors')
    table = EventTable.from_config(config)
    events = table.summary()
    steps = table.delta_ticks()
    events['travel'] = float((steps.astype(float) ** 2).sum()
                             / (2.0 * float(steps.sum())) / table.scale) if steps.size else None

    progress('Farey analysis')
    check = check_prediction(table)
    lower, upper = farey_neighbours(dm / dc, max(1, sensors - 1))
    farey = {
        'ratio': str(dm / dc), 'order': max(1, sensors - 1),
        'neighbours': [str(lower), str(upper)],
        'predicted': [{'value': float(p.value),
                       'vectors': [{'marks': v.marks, 'sensors': v.sensors}
                                   for v in p.vectors]}
                      for p in farey_steps(dc, dm, sensors, marks)],
        'observed': [float(v) for v in check.observed],
        'missing': [float(v) for v in check.missing],
        'unexpected': [float(v) for v in check.unexpected],
        'ok': check.ok,
    }

    # dm with the same sensor count, on a grid that contains the configured dm.
    step = fraction_gcd(GRID, dm)
    low, high = default_dm_range(h, sensors, step)
    low, high = min(low, dm), max(high, dm)
    progress(f'dm sweep with {sensors} sensors: {fmt(float(low))}..{fmt(float(high))} by '
             f'{fmt(float(step))}')
    same = sweep_dm(dc, marks, h, low, high, step, sensors=sensors)
    order = same.order('travel')
    here = same.index_of(dm)
    rank = int((order == here).nonzero()[0][0]) + 1 if here is not None and (
        order == here).any() else None
    same_top = [same.candidate(int(i)) for i in order[:5]]

    wide_low, wide_high = default_dm_range(h, None, GRID, max_sensors)
    progress(f'dm sweep over 2..{max_sensors} sensors: {fmt(float(wide_low))}..'
             f'{fmt(float(wide_high))} by {fmt(float(GRID))}')
    wide = sweep_dm(dc, marks, h, wide_low, wide_high, GRID)
    per_count = wide.best_per_sensor_count('travel')

    ratios = []
    for r in vernier_ratios(dc, h, max_sensors):
        t = EventTable(marks, dc, r.dm, r.sensors)
        first = t.deltas()[0] if t.count > 1 else None
        ratios.append({'dm': float(r.dm), 'dm_exact': str(r.dm), 'p': r.p, 'q': r.q,
                       'sensors': r.sensors, 'rho_max': float(t.rho_max),
                       'distinct': t.count, 'min_delta': float(r.min_delta),
                       'min_count': first.count if first else 0,
                       'mean': t.mean_delta, 'variance': t.variance_delta,
                       'coincident': t.summary()['coincident']})

    range_target = table.rho_max
    dc_values = [] if marks < 2 else grid(
        max(GRID, math.ceil((range_target - h) / (marks - 1) / GRID) * GRID),
        math.ceil(range_target / (marks - 1) / GRID) * GRID, GRID)
    progress(f'dc sweep for the range {fmt(float(range_target))} m: {len(dc_values)} dc '
             f'values x {len(same)} dm')
    dc_top = sweep_dc(marks, h, range_target, dc_values, low, high, step, sensors)[:5]

    report = {
        'config': winch_dict(config),
        'sweep_offset': float(config.rho_offset),
        'events': events,
        'farey': farey,
        'dm_same_sensors': {
            'sensors': sensors, 'dm_min': float(low), 'dm_max': float(high),
            'dm_step': float(step), 'values': len(same), 'rule': 'travel',
            'configured_rank': rank, 'best': [cand(c) for c in same_top],
        },
        'best_per_sensor_count': [cand(c) for c in per_count],
        'vernier_ratios': ratios,
        'dc_for_range': {'rho_target': float(range_target), 'sensors': sensors,
                         'best': [cand(c) for c in dc_top]},
        'colours': colour_options(marks),
        'figures': {},
    }
    if out_dir is not None:
        progress(f'figures in {out_dir}')
        from cable_vernier.plots import plot_delta_vs_rho, plot_mean_variance
        panels = [table]
        titles = [f'configured: dm {fmt(float(dm))}, dc {fmt(float(dc))}, {marks} marks, '
                  f'{sensors} sensors']
        if same_top and same_top[0].dm != dm:
            best = same_top[0]
            panels.append(EventTable(marks, dc, best.dm, sensors))
            titles.append(f'best with {sensors} sensors: dm {fmt(float(best.dm))}')
        figures = report['figures']
        figures['delta_vs_rho'] = plot_delta_vs_rho(
            panels, os.path.join(out_dir, 'delta_vs_rho.png'), titles)
        figures['mean_variance_dm'] = plot_mean_variance(
            same, os.path.join(out_dir, 'mean_variance_dm.png'),
            highlight=[dm] + [c.dm for c in same_top[:1]],
            title=f'Δρ against dm with {sensors} sensors: dc {fmt(float(dc))}, {marks} marks')
        figures['mean_variance_all'] = plot_mean_variance(
            wide, os.path.join(out_dir, 'mean_variance_all.png'), highlight=[dm],
            title=f'Δρ against dm, 2..{max_sensors} sensors: dc {fmt(float(dc))}, '
                  f'{marks} marks, h {fmt(float(h))}')
    progress('done')
    return report


def row(c: dict, with_dc: bool = False) -> str:
    return ((f'{fmt(c["dc"]):>6} ' if with_dc else '')
            + f'{fmt(c["dm"]):>7} {c["sensors"]:>7} {fmt(c["rho_max"]):>8} '
            f'{c["distinct"]:>6} {fmt(c["min_delta"]):>7} ×{c["min_count"]:<4} '
            f'{c["mean"]:>8.4f} {c["variance"]:>8.5f} {c["travel"]:>7.4f}')


def header(with_dc: bool = False) -> str:
    return ('    ' + (f'{"dc":>6} ' if with_dc else '')
            + f'{"dm":>7} {"sensors":>7} {"rho_max":>8} {"events":>6} {"min Δρ":>13} '
            f'{"mean":>8} {"variance":>8} {"travel":>7}')


def print_report(r: dict) -> None:
    w, e, f = r['config'], r['events'], r['farey']
    print(f'== Design report: winch {w["name"]} ==')
    print(f'{w["marks"]} marks every dc = {fmt(w["dc"])} m (window {w["window"]}), '
          f'{w["sensors"]} sensors every dm = {fmt(w["dm"])} m in a {fmt(w["height"])} m mast, '
          f'dead length {fmt(w["dead_length"])} m, cable {fmt(w["total_cable_length"])} m '
          '(eq. 1)')
    print()
    print('-- Sensor events (eq. 4) --')
    print(f'{e["distinct"]} distinct event lengths from {fmt(e["rho_min"])} to '
          f'{fmt(e["rho_max"])} m ({e["coincident"]} (mark, sensor) pairs coincide with '
          'another and add nothing)')
    print(f'Δρ mean {e["mean"]:.5f} m, sample variance {e["variance"]:.5f} m², mean travel '
          f'since the last event {e["travel"]:.4f} m')
    print('  ' + ', '.join(f'{fmt(d["value"])} m ×{d["count"]}' for d in e['delta_rho']))
    print()
    print('-- Farey analysis (section 5.1) --')
    print(f'dm/dc = {f["ratio"]}; closest fractions of order kmax-1 = {f["order"]}: '
          f'{f["neighbours"][0]} below, {f["neighbours"][1]} above')
    print('possible Δρ, with the (Δmark, Δsensor) from one event to the next that give it:')
    for p in f['predicted']:
        print(f'  {fmt(p["value"]):>8} m  ' + ' or '.join(
            f'({v["marks"]:+d}, {v["sensors"]:+d})' for v in p['vectors']))
    verdict = 'every observed Δρ is predicted' if f['ok'] else (
        'PREDICTION FAILED for ' + ', '.join(fmt(v) for v in f['unexpected']))
    missing = ('; possible but not realised here: ' + ', '.join(fmt(v) for v in f['missing'])
               if f['missing'] else '; all of them occur')
    print(verdict + missing)
    print()
    s = r['dm_same_sensors']
    print(f'-- Sensor spacing with {s["sensors"]} sensors (section 5.2): dm '
          f'{fmt(s["dm_min"])}..{fmt(s["dm_max"])} by {fmt(s["dm_step"])} m, '
          f'{s["values"]} values --')
    if r['sweep_offset']:
        print(f'note: the sweeps use the paper\'s dead length b = h - dm; this winch\'s b '
              f'shifts every length by {fmt(r["sweep_offset"])} m, so its own figures above '
              'differ slightly from its row below')
    print(f'ranked by mean travel since the last event (lower = less encoder-only '
          f'interpolation); the configured dm {fmt(w["dm"])} ranks '
          f'{s["configured_rank"]} of {s["values"]}')
    print(header())
    for n, c in enumerate(s['best'], 1):
        print(f'{n:>3} ' + row(c))
    print()
    print('-- Best dm for each sensor count --')
    print(header())
    for c in r['best_per_sensor_count']:
        mark = ' <- configured count' if c['sensors'] == w['sensors'] else ''
        print('    ' + row(c) + mark)
    print()
    print('-- dm with the most minimal steps: dm/dc = p/(p-1) or p/(p+1) (section 5.2) --')
    print(f'    {"dm":>10} {"p/q":>6} {"sensors":>7} {"rho_max":>8} {"events":>6} '
          f'{"min Δρ":>13} {"mean":>8} {"variance":>8} coincident')
    for v in r['vernier_ratios']:
        exact = '' if len(fmt(v['dm'])) <= 6 else ' ≈'
        print(f'    {fmt(v["dm"], 5) + exact:>10} {v["p"]:>3}/{v["q"]:<2} {v["sensors"]:>7} '
              f'{fmt(v["rho_max"], 5):>8} {v["distinct"]:>6} {fmt(v["min_delta"], 4):>7} '
              f'×{v["min_count"]:<4} {v["mean"]:>8.4f} {v["variance"]:>8.5f} '
              f'{v["coincident"]:>5}')
    print()
    d = r['dc_for_range']
    print(f'-- Mark spacing for the same range (rho_max >= {fmt(d["rho_target"])} m, '
          f'{w["marks"]} marks, {d["sensors"]} sensors) --')
    if d['best']:
        print(header(True))
        for n, c in enumerate(d['best'], 1):
            print(f'{n:>3} ' + row(c, True))
    else:
        print('no dc on the grid reaches that range')
    print()
    print('-- Colours and window (section 3) --')
    used = ', '.join(f'{p["name"]} ×{p["marks"]}' for p in w['palette'])
    print(f'sequence {w["sequence"]} ({used}); every window of {w["window"]} colours is unique,'
          f' so a sensor identifies a mark after reading {w["window"]} marks')
    print(f'for {w["marks"]} marks: ' + '; '.join(
        f'{o["colours"]} colours need window {o["window"]} (up to {o["max_marks"]} marks)'
        for o in r['colours']))
    if r['figures']:
        print()
        print('-- Figures --')
        for name, path in r['figures'].items():
            print(f'{name}: {path}')


def run(args: argparse.Namespace) -> int:
    if args.max_sensors < 2:
        raise ConfigError('--max-sensors', 'must be at least 2')
    try:
        config = load_config(args.config)
    except ConfigError as exc:
        raise ConfigError('--config', str(exc)) from None
    progress = Progress()
    calibration = None
    if args.calibration:
        calibration = read_calibration(args.calibration)
        built = (calibration['sensors'], calibration['marks'])
        if built != (config.mast.sensors, config.cable.marks):
            raise ConfigError('--calibration', f'{args.calibration} is for '
                              f'{calibration["sensors"]} sensors and {calibration["marks"]} '
                              f'marks, {config.name} has {config.mast.sensors} and '
                              f'{config.cable.marks}')
    report = build_report(config, None if args.no_plots else args.out, args.max_sensors,
                          progress)
    if calibration is not None:
        report['calibration'] = {k: calibration[k] for k in (
            'sensor_offsets', 'sensor_offset_sigmas', 'mark_errors', 'mark_error_sigmas')}
        report['calibration']['file'] = args.calibration
    if args.json:
        print_json(report)
    else:
        print_report(report)
        if calibration is not None:
            print(f'\nThe mast and the cable as built ({args.calibration}, learned from '
                  f'{calibration.get("pairs", "?")} event pairs):')
            print_offsets(list(zip(calibration['sensor_offsets'],
                                   calibration['sensor_offset_sigmas'])),
                          list(zip(calibration['mark_errors'],
                                   calibration['mark_error_sigmas'])))
    return 0 if report['farey']['ok'] else 1
