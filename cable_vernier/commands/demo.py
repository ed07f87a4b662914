"""``cable-vernier demo``: the live demo of a simulated CDPR on a real ROS 2 graph.

By default the four winches of config/robots/cdpr4.yaml at the top corners of a 20 m x 20 m
x 15 m frame (an estimator node and a simulated winch node each, all talking over DDS in
this process), the platform's statics stretching the cables, a cdpr_monitor; auto-
initialization of every winch through its ``~/auto_init`` service, then a platform
trajectory; prints a table per winch, the platform's pose error and the faults flagged,
and writes a PNG plot of the errors.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

from cable_vernier.commands.common import positive_float_arg, positive_int_arg, print_json

NAME = 'demo'
HELP = 'live demo: simulated 4-winch CDPR, auto-init over ROS services, then tracking'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--robot', default='cdpr4', metavar='FILE',
                        help='robot description (a path, or a name in config/robots/; '
                        'default cdpr4)')
    parser.add_argument('--winches', type=positive_int_arg, default=None, metavar='N',
                        help="the robot's first N winches (default all)")
    parser.add_argument('--fault', default=None, metavar='WINCH:offset=M|WINCH:slip=M_PER_S',
                        help="add an offset (m) or a slip (m/s) to one winch's published "
                        'length from --fault-at on')
    parser.add_argument('--no-strain-prior', action='store_true',
                        help="the estimators do not follow the monitor's predicted strain")
    parser.add_argument('--no-length-prior', action='store_true',
                        help='the monitor offers no predicted length to the winches still '
                        'identifying')
    parser.add_argument('--fault-at', type=positive_float_arg, default=20.0, metavar='S',
                        help='seconds of tracking when the fault starts (default 20)')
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
    parser.add_argument('--lockstep', action='store_true',
                        help='no ROS graph: the same winches, estimators and control law '
                        'stepped in simulated time, so a seed gives the same figures every '
                        'run (--via ros or canopen; doc/can.md)')
    parser.add_argument('--compare', action='store_true',
                        help='with --lockstep: run the topic path and the CANopen path on the '
                        'seed and print the differences of their figures')


def mm(value: Any) -> str:
    return '-' if value is None else f'{value * 1000:.1f}'


def print_winches(winches: list, residual: bool) -> None:
    """The per-winch table of the live and the lockstep demo (``residual``: the monitor's
    worst normalized residual, live only)."""
    last = f' {"worst |w|":>9}' if residual else ''
    print(f'{"winch":<8} {"init":<5} {"found (m)":>9} {"travel (m)":>10} {"RMS (mm)":>9} '
          f'{"max (mm)":>9} {"encoder-only max (mm)":>22}{last}')
    for w in winches:
        found = '-' if w['length_found'] is None else f'{w["length_found"]:.3f}'
        travel = '-' if w['init_travel'] is None else f'{w["init_travel"]:.2f}'
        print(f'{w["name"]:<8} {"yes" if w["initialized"] else "NO":<5} {found:>9} '
              f'{travel:>10} {mm(w["rms"]):>9} {mm(w["max"]):>9} '
              f'{mm(w["encoder_only_max"]):>22}'
              + (f' {w["worst_normalized_residual"]:>9.1f}' if residual else ''))


def plot(result: dict[str, Any], path: str) -> str:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (top, bottom, pose) = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for w in result['winches']:
        if not w.get('samples'):
            continue
        top.plot(w['times'], w['error'] * 1000, lw=0.8, label=w['name'])
        bottom.plot(w['times'], w['encoder_error'] * 1000, lw=0.8, label=w['name'])
    platform = result.get('platform') or {}
    if platform.get('samples'):
        pose.plot(platform['times'], platform['position_error'] * 1000, lw=0.8, color='k',
                  label='platform position')
    for f in result.get('faults', []):
        pose.axvline(f['injected_at'], color='r', lw=0.8, label=f'{f["winch"]} fault')
        if f['flagged_at'] is not None:
            pose.axvline(f['flagged_at'], color='r', ls='--', lw=0.8, label='flagged')
    top.set_ylabel('Vernier estimator error (mm)')
    bottom.set_ylabel('encoder-only error (mm)')
    pose.set_ylabel('platform position error (mm)')
    pose.set_xlabel('time since the end of auto-initialization (s)')
    top.set_title('Cable length error against the simulated truth')
    for ax in (top, bottom, pose):
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper left', fontsize='small')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    from cable_vernier.app.demo import demo_robot, DemoOptions, parse_fault, run_demo
    from cable_vernier.core.errors import ConfigError
    fault = parse_fault(args.fault, args.fault_at) if args.fault else None
    options = DemoOptions(winches=args.winches, duration=args.duration, rate=args.rate,
                          init_velocity=args.init_velocity, seed=args.seed, via=args.via,
                          robot=args.robot, fault=fault,
                          strain_prior=not args.no_strain_prior,
                          length_prior=not args.no_length_prior)
    if args.compare and not args.lockstep:
        raise ConfigError('--compare', 'only with --lockstep')
    if args.lockstep and args.via == 'can':
        raise ConfigError('--lockstep', 'paths: --via ros or --via canopen (not can)')
    robot = demo_robot(options)           # the errors of --robot, --winches, --fault first
    if args.lockstep:
        return lockstep(args, options)
    result = run_demo(options)
    if args.plot:
        plot(result, args.plot)
    keys = ('name', 'initialized', 'init_travel', 'rms', 'max', 'encoder_only_max',
            'encoder_only_rms', 'length_found', 'init_time', 'samples',
            'worst_normalized_residual', 'init_message')
    winches = [{k: w.get(k) for k in keys} for w in result['winches']]
    platform = {k: result['platform'].get(k) for k in
                ('position_rms', 'position_max', 'orientation_rms', 'samples',
                 'true_residual_max')}
    if args.json:
        print_json({'winches': winches, 'platform': platform, 'faults': result['faults'],
                    'false_flags': result['false_flags'],
                    'flags_true_cables_disagreeing': result['flags_true_cables_disagreeing'],
                    'robot': result['robot'],
                    'duration': args.duration, 'judged_from': result['judged_from'],
                    'wall_time': round(result['wall_time'], 1), 'plot': args.plot or None})
    else:
        n = len(winches)
        plural = 'es' if n > 1 else ''
        print(f'Simulated CDPR {result["robot"]} ({robot.model}), {n} winch{plural}; '
              f'auto-init then {args.duration:g} s of tracking '
              f'({result["wall_time"]:.0f} s wall time)')
        print_winches(winches, residual=True)
        print(f'platform position error from {result["judged_from"]:g} s of tracking: RMS '
              f'{mm(platform["position_rms"])} mm, max {mm(platform["position_max"])} mm'
              + (f', orientation RMS {platform["orientation_rms"] * 1000:.2f} mrad'
                 if robot.model == 'pose' and platform['orientation_rms'] is not None
                 else ''))
        for f in result['faults']:
            when = ('never flagged' if f['flagged_at'] is None else
                    f'flagged at {f["flagged_at"]:.2f} s'
                    + (', winch named' if f['named'] else ', winch not named'))
            print(f'fault {f["winch"]} {f["kind"]} {f["value"]:g} from {f["injected_at"]:g} '
                  f's: {when}')
        print(f'false flags: {result["false_flags"]}'
              + (f' ({result["flags_true_cables_disagreeing"]} more raised while the true '
                 'cables disagreed: the process fell behind its inputs)'
                 if result['flags_true_cables_disagreeing'] else ''))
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


def lockstep(args: argparse.Namespace, options: Any) -> int:
    """``--lockstep`` (and ``--compare``): the demo in simulated time, no ROS graph."""
    from cable_vernier.app.demo_lockstep import compare_paths, run_lockstep
    if args.compare:
        result = compare_paths(options)
        if args.json:
            print_json(result)
        else:
            print(f'Lockstep demo, seed {options.seed}, {options.duration:g} s of tracking: '
                  'CANopen path minus topic path')
            print(f'{"winch":<8} {"max ros":>8} {"max co":>8} {"diff":>8} {"RMS ros":>8} '
                  f'{"RMS co":>8} {"diff":>8} {"angle diff":>10}   (mm, mm, ..., counts)')
            for w in result['winches']:
                def pair(key: str) -> str:
                    return f'{mm(w[key]["ros"]):>8} {mm(w[key]["canopen"]):>8}'
                angle = w['angle_difference_counts_max']
                print(f'{w["name"]:<8} {pair("max")} {mm(w["max_difference"]):>8} '
                      f'{pair("rms")} {mm(w["rms_difference"]):>8} '
                      f'{"-" if angle is None else f"{angle:.0f}":>10}')
            print(f'worst |max difference|: {mm(result["worst_max_difference"])} mm')
        bad = result['worst_max_difference'] is None or any(
            w['samples']['ros'] != w['samples']['canopen'] for w in result['winches'])
        return 1 if bad else 0
    result = run_lockstep(options)
    keys = ('name', 'initialized', 'init_travel', 'rms', 'max', 'encoder_only_max',
            'encoder_only_rms', 'length_found', 'init_time', 'samples')
    winches = [{k: w.get(k) for k in keys} for w in result['winches']]
    if args.json:
        print_json({'winches': winches, 'platform': result['platform'], 'via': result['via'],
                    'lockstep': True, 'seed': options.seed, 'robot': result['robot'],
                    'duration': options.duration, 'transport': result['transport'],
                    'wall_time': round(result['wall_time'], 1)})
    else:
        print(f'Lockstep demo over {result["via"]}, seed {options.seed}, '
              f'{options.duration:g} s of tracking ({result["wall_time"]:.0f} s wall time)')
        print_winches(winches, residual=False)
    return 1 if any(not w['initialized'] or not w['samples'] for w in winches) else 0
