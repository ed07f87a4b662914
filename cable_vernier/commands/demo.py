"""``cable-vernier demo``: the live demo of a simulated CDPR on a real ROS 2 graph.

Four winches at the top corners of a 20 m x 20 m x 15 m frame (an estimator node and a
simulated winch node each, all talking over DDS in this process), auto-initialization of
every winch through its ``~/auto_init`` service, then a platform trajectory; prints a table
per winch and writes a PNG plot of the errors.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

from cable_vernier.commands.common import positive_float_arg, positive_int_arg, print_json
from cable_vernier.core.errors import ConfigError

NAME = 'demo'
HELP = 'live demo: simulated 4-winch CDPR, auto-init over ROS services, then tracking'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--winches', type=positive_int_arg, default=4, metavar='N',
                        help='number of winches, 1..4 (default 4)')
    parser.add_argument('--duration', type=positive_float_arg, default=45.0, metavar='S',
                        help='seconds of tracking after the auto-initialization (default 45)')
    parser.add_argument('--json', action='store_true', help='machine-readable output')
    parser.add_argument('--plot', default='demo_errors.png', metavar='FILE',
                        help="PNG plot of the errors (default demo_errors.png; '' = none)")
    parser.add_argument('--rate', type=positive_float_arg, default=100.0, metavar='HZ',
                        help='simulated sensor rate (default 100)')
    parser.add_argument('--init-velocity', type=positive_float_arg, default=4.0,
                        metavar='RAD_S', help='drum speed during auto-init (default 4)')
    parser.add_argument('--seed', type=int, default=0, help='noise seed (default 0)')
    parser.add_argument('--via', choices=('ros', 'can', 'canopen'), default='ros',
                        help='ros: winch_sim publishes the sensor topics (default); can: the '
                        'simulated encoders, colour sensors and drives are CAN devices on a '
                        'python-can virtual bus, decoded by a can_bridge node; canopen: the '
                        'same with CiA 406 encoders and CiA 402 drives as canopen LocalNodes')


def mm(value: Any) -> str:
    return '-' if value is None else f'{value * 1000:.1f}'


def plot(result: dict[str, Any], path: str) -> str:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for w in result['winches']:
        if not w.get('samples'):
            continue
        top.plot(w['times'], w['error'] * 1000, lw=0.8, label=w['name'])
        bottom.plot(w['times'], w['encoder_error'] * 1000, lw=0.8, label=w['name'])
    top.set_ylabel('Vernier estimator error (mm)')
    bottom.set_ylabel('encoder-only error (mm)')
    bottom.set_xlabel('time since the end of auto-initialization (s)')
    top.set_title('Cable length error against the simulated truth')
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper left', fontsize='small')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    if args.winches > 4:
        raise ConfigError('--winches', f'the frame has 4 top corners (got {args.winches})')
    from cable_vernier.app.demo import DemoOptions, run_demo
    options = DemoOptions(winches=args.winches, duration=args.duration, rate=args.rate,
                          init_velocity=args.init_velocity, seed=args.seed, via=args.via)
    result = run_demo(options)
    if args.plot:
        plot(result, args.plot)
    keys = ('name', 'initialized', 'init_travel', 'rms', 'max', 'encoder_only_max',
            'encoder_only_rms', 'length_found', 'init_time', 'samples', 'init_message')
    winches = [{k: w.get(k) for k in keys} for w in result['winches']]
    if args.json:
        print_json({'winches': winches, 'duration': args.duration,
                    'wall_time': round(result['wall_time'], 1),
                    'plot': args.plot or None})
    else:
        plural = 'es' if args.winches > 1 else ''
        print(f'Simulated CDPR, {args.winches} winch{plural}, frame 20 m x 20 m x 15 m; '
              f'auto-init then {args.duration:g} s of tracking '
              f'({result["wall_time"]:.0f} s wall time)')
        print(f'{"winch":<8} {"init":<5} {"found (m)":>9} {"travel (m)":>10} {"RMS (mm)":>9} '
              f'{"max (mm)":>9} {"encoder-only max (mm)":>22}')
        for w in winches:
            found = '-' if w['length_found'] is None else f'{w["length_found"]:.3f}'
            travel = '-' if w['init_travel'] is None else f'{w["init_travel"]:.2f}'
            print(f'{w["name"]:<8} {"yes" if w["initialized"] else "NO":<5} {found:>9} '
                  f'{travel:>10} {mm(w["rms"]):>9} {mm(w["max"]):>9} '
                  f'{mm(w["encoder_only_max"]):>22}')
        for w in winches:
            if not w['initialized']:
                print(f'{w["name"]}: auto-init failed: {w["init_message"]}')
        if args.plot:
            print(f'error plot: {args.plot}')
    failed = [w for w in winches if not w['initialized'] or not w['samples']]
    if failed:
        print(f'cable-vernier demo: {len(failed)} winch(es) not initialized', file=sys.stderr)
        return 1
    return 0
