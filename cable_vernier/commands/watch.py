"""``cable-vernier watch [NS ...]``: the winches live in the terminal, without ROS tools.

A few times a second (``--rate``): per winch its diagnostics level and state, length, sigma,
velocity, how fresh the length is and how many arrive per second, the last matched event and
the sensors that are not ok; and the platform position when a ``platform_pose`` is
published (``--pose-topic``). Without NS, every winch_estimator on the graph (found again
every few seconds). On a terminal the screen is redrawn; otherwise (a pipe, a log) one
snapshot is printed per refresh. ``--once`` prints one snapshot after ``--discovery-time``
and exits (1 when no winch was found); ``--json`` prints snapshots as JSON lines. Network
defaults as every other command (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from cable_vernier.commands.common import positive_float_arg

NAME = 'watch'
HELP = "watch the winches live: state, length, sigma, last event, health (no ROS tools)"
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE', None: '-'}
CLEAR = '\x1b[H\x1b[2J'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('namespaces', nargs='*', metavar='NS',
                        help='namespaces of the winches to watch (default: every '
                             'winch_estimator found)')
    parser.add_argument('--node', default='winch_estimator', metavar='NAME',
                        help='name of the estimator nodes (default winch_estimator)')
    parser.add_argument('--rate', type=positive_float_arg, default=4.0, metavar='HZ',
                        help='refreshes per second (default 4)')
    parser.add_argument('--duration', type=positive_float_arg, default=None, metavar='S',
                        help='stop after S seconds (default: until Ctrl-C)')
    parser.add_argument('--discovery-time', type=positive_float_arg, default=3.0,
                        metavar='S', help='with --once: seconds to find the winches and '
                        'hear from them before the snapshot (default 3; named winches: '
                        'as soon as each was heard)')
    parser.add_argument('--once', action='store_true',
                        help='print one snapshot after --discovery-time and exit')
    parser.add_argument('--pose-topic', default='/platform_pose', metavar='TOPIC',
                        help='geometry_msgs/PoseWithCovarianceStamped of the platform '
                             '(default /platform_pose)')
    parser.add_argument('--json', action='store_true',
                        help='snapshots as JSON, one per line')


def number(value: float | None, scale: float = 1.0, digits: int = 4) -> str:
    # (+ 0.0: no '-0.000' for a drum at rest)
    return '-' if value is None else f'{round(value * scale, digits) + 0.0:.{digits}f}'


def render(snapshot: dict[str, Any]) -> str:
    """The snapshot as a text table (one line per winch, then the platform)."""
    lines = [f'{"winch":<10} {"level":<5} {"state":<12} {"length m":>10} {"sigma mm":>8} '
             f'{"vel m/s":>8} {"age s":>6} {"Hz":>6}  last event / sensors']
    for w in snapshot['winches']:
        event = w['last_event']
        seen = '-' if event is None else (
            f'sensor {int(event["sensor"])} mark {int(event["mark"])} '
            f'{"accepted" if event["accepted"] else "refused"} '
            f'residual {event["residual"] * 1000:+.1f} mm')
        bad = {k: v for k, v in w['sensors'].items() if v != 'ok'}
        if bad:
            seen += '; ' + ', '.join(f'{k} {v}' for k, v in sorted(bad.items()))
        lines.append(
            f'{w["namespace"]:<10} {LEVELS.get(w["level"], "?"):<5} '
            f'{(w["state"] or "-"):<12} {number(w["length"]):>10} '
            f'{number(w["sigma"], 1000, 1):>8} {number(w["velocity"], 1, 3):>8} '
            f'{number(w["length_age"], 1, 1):>6} {w["length_rate"]:>6.0f}  {seen}')
        if w['level'] is not None and w['level'] > 0 and w['message']:
            lines.append(f'{"":<10} {w["message"]}')
    if not snapshot['winches']:
        lines.append('(no winch_estimator found yet)')
    pose = snapshot['platform']
    if pose is not None:
        x, y, z = pose['position']
        sx, sy, sz = pose['position_sigma']
        lines.append(f'platform  x {x:.4f} y {y:.4f} z {z:.4f} m  (sigma {sx * 1000:.1f} / '
                     f'{sy * 1000:.1f} / {sz * 1000:.1f} mm, {pose["age"]:.1f} s old)')
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    from cable_vernier.ros.operator_client import node_path, OperatorClient
    from cable_vernier.ros.watcher import Watcher
    named = [node_path(ns, args.node) for ns in args.namespaces] or None
    terminal = sys.stdout.isatty() and not args.json
    with OperatorClient(args.node) as client:
        watcher = Watcher(client, named, args.pose_topic)
        if args.once:
            # Named winches: as soon as each was heard (at most --discovery-time); without
            # names the whole time is waited, for every winch to be found.
            watcher.spin_for(args.discovery_time, watcher.heard_from_all if named else None)
            snapshot = watcher.snapshot()
            print(json.dumps(snapshot) if args.json else render(snapshot), flush=True)
            return 0 if snapshot['winches'] else 1
        end = None if args.duration is None else time.monotonic() + args.duration
        try:
            while end is None or time.monotonic() < end:
                watcher.spin_for(1.0 / args.rate)
                snapshot = watcher.snapshot()
                if args.json:
                    print(json.dumps(snapshot), flush=True)
                elif terminal:
                    print(CLEAR + render(snapshot), flush=True)
                else:
                    print(render(snapshot) + '\n', flush=True)
        except KeyboardInterrupt:
            pass
    return 0
