"""``cable-vernier auto-init [NS ... | --all]``: auto-initialize winches without ROS tools.

Calls every winch's ``~/auto_init`` (std_srvs/Trigger) at once, shows on stderr where each
drum is while it moves (its /diagnostics state, hypotheses alive, cable travel and the
lengths it publishes), prints each answer as it comes, and exits 1 when any winch failed,
was not found or did not answer within ``--timeout`` (an auto-init still running then is
aborted with ``~/reset``, which stops its drum). The same network defaults as every other
command: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set, ROS_DOMAIN_ID as set.
"""
from __future__ import annotations

import argparse
import sys

from cable_vernier.commands.common import positive_float_arg, print_json

NAME = 'auto-init'
HELP = 'auto-initialize winches through their ~/auto_init service (no ROS tools needed)'


def add_winch_arguments(parser: argparse.ArgumentParser, allow_all: bool) -> None:
    """NS ... (and --all), --node, --discovery-time, --timeout, --json: shared with reset."""
    parser.add_argument('namespaces', nargs='*', metavar='NS',
                        help='namespace of a winch (winch1 or /winch1: the node '
                             '/winch1/winch_estimator), or a full node name')
    if allow_all:
        parser.add_argument('--all', action='store_true',
                            help='every winch_estimator node with an ~/auto_init service '
                                 'found within --discovery-time')
    parser.add_argument('--node', default='winch_estimator', metavar='NAME',
                        help='name of the estimator nodes (default winch_estimator)')
    parser.add_argument('--discovery-time', type=positive_float_arg, default=3.0, metavar='S',
                        help='seconds to find the winches and match their services '
                             '(default 3; --all waits all of it)')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_winch_arguments(parser, allow_all=True)
    parser.add_argument('--timeout', type=positive_float_arg, default=90.0, metavar='S',
                        help='seconds to wait for the answers (default 90); a winch still '
                             'running then is aborted with ~/reset and counts as failed')
    parser.add_argument('--progress', type=float, default=1.0, metavar='S',
                        help='seconds between progress lines on stderr (default 1; 0 = none)')


def winch_nodes(args: argparse.Namespace, client) -> list[str] | None:
    """The estimator nodes to call, or None (with the reason on stderr) when there are none."""
    from cable_vernier.ros.operator_client import node_path
    if getattr(args, 'all', False):
        nodes = client.discover(args.discovery_time)
        if not nodes:
            print(f'cable-vernier {args.command}: no {args.node} node with an ~/auto_init '
                  f'service found in {args.discovery_time:g} s ({network()})', file=sys.stderr)
            return None
        return nodes
    return list(dict.fromkeys(node_path(ns, args.node) for ns in args.namespaces))


def network() -> str:
    """What this process can discover, for the 'not found' messages."""
    import os
    domain = os.environ.get('ROS_DOMAIN_ID', '') or '0'
    scope = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')
    text = f'ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE={scope}'
    if scope == 'LOCALHOST':
        text += ': winches on this host and in this network namespace only'
    peers = os.environ.get('ROS_STATIC_PEERS', '')
    return text + (f', ROS_STATIC_PEERS={peers}' if peers else '')


def check_selection(args: argparse.Namespace) -> None:
    from cable_vernier.commands.common import UsageError
    if getattr(args, 'all', False) and args.namespaces:
        raise UsageError('give winch namespaces or --all, not both')
    if not getattr(args, 'all', False) and not args.namespaces:
        raise UsageError('give the namespace of at least one winch'
                         + (' (or --all)' if hasattr(args, 'all') else ''))


def answer_line(c) -> str:
    if c.success:
        word = 'ok'
    elif c.timed_out:
        word = 'TIMEOUT'
    elif not c.found:
        word = 'NOT FOUND'
    else:
        word = 'FAILED'
    took = '' if c.elapsed is None or not c.found else f' ({c.elapsed:.1f} s)'
    return f'{c.namespace}: {word}: {c.message}{took}'


def print_answers(args: argparse.Namespace, calls, what: str) -> int:
    failed = [c for c in calls if not c.success]
    if args.json:
        print_json({'service': what, 'ok': not failed,
                    'winches': [c.as_dict() for c in calls]})
    if failed:
        print(f'cable-vernier {args.command}: {len(failed)} of {len(calls)} winch(es) '
              f'failed ({", ".join(c.namespace for c in failed)})', file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    check_selection(args)
    from cable_vernier.ros.operator_client import OperatorClient

    def on_answer(c) -> None:
        if not args.json:
            print(answer_line(c), flush=True)

    def on_progress(elapsed: float, calls) -> None:
        pending = [c for c in calls if c.success is None]
        if pending:
            print(f'auto-init {elapsed:5.1f} s  ' + ' | '.join(
                f'{c.namespace}: {c.progress()}' for c in pending), file=sys.stderr,
                flush=True)

    with OperatorClient(args.node) as client:
        nodes = winch_nodes(args, client)
        if nodes is None:
            return 1
        if args.progress > 0:
            print(f'auto-init of {len(nodes)} winch(es): {", ".join(nodes)}', file=sys.stderr,
                  flush=True)
        calls = client.call_all(nodes, 'auto_init', args.timeout, args.discovery_time,
                                follow=args.progress > 0, on_answer=on_answer,
                                on_progress=on_progress if args.progress > 0 else None,
                                progress_period=max(args.progress, 0.05))
    return print_answers(args, calls, 'auto_init')
