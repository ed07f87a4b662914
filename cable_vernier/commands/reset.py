"""``cable-vernier reset NS ...``: make winches forget their length (``~/reset``).

An auto-init running on the winch is aborted (its drum stopped). Exit 1 when a winch was not
found or did not answer within ``--timeout``; network defaults as every other command."""
from __future__ import annotations

import argparse

from cable_vernier.commands.auto_init import (add_winch_arguments, answer_line,
                                              check_selection, print_answers, winch_nodes)
from cable_vernier.commands.common import positive_float_arg

NAME = 'reset'
HELP = 'make winches forget their cable length through their ~/reset service'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_winch_arguments(parser, allow_all=False)
    parser.add_argument('--timeout', type=positive_float_arg, default=10.0, metavar='S',
                        help='seconds to wait for the answers (default 10)')


def run(args: argparse.Namespace) -> int:
    check_selection(args)
    from cable_vernier.ros.operator_client import OperatorClient

    def on_answer(c) -> None:
        if not args.json:
            print(answer_line(c), flush=True)
    with OperatorClient(args.node) as client:
        calls = client.call_all(winch_nodes(args, client), 'reset', args.timeout,
                                args.discovery_time, on_answer=on_answer)
    return print_answers(args, calls, 'reset')
