"""``cable-vernier``: one console script, one subcommand per module of cable_vernier.commands.

Each command module has ``add_arguments(parser)`` and ``run(args) -> int``; ``main`` never
lets a traceback reach the user for bad input: VernierError and argument errors become one
line on stderr and a non-zero exit code.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from cable_vernier import __version__
from cable_vernier.core.errors import VernierError

# (subcommand, module under cable_vernier.commands, one-line help)
COMMANDS: list[tuple[str, str, str]] = [
    ('sequence', 'sequence', 'generate or check a mark colour sequence'),
    ('events', 'events', 'sensor-event table of a winch geometry (eq. 4)'),
]


class UsageError(Exception):
    """A bad command line; the message names the argument."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog='cable-vernier', description=__doc__.splitlines()[0])
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', parser_class=Parser)
    sub.required = True
    for name, module_name, help_text in COMMANDS:
        module = importlib.import_module(f'cable_vernier.commands.{module_name}')
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.run(args) or 0)
    except UsageError as exc:
        print(f'cable-vernier: error: {exc}', file=sys.stderr)
        return 2
    except VernierError as exc:
        print(f'cable-vernier: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('cable-vernier: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == '__main__':
    sys.exit(main())
