"""``cable-vernier``: one console script, one subcommand per module of cable_vernier.commands.

Each command module defines ``NAME`` (the subcommand), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``; modules are found by listing the
package, so adding a subcommand touches no shared file. ``main`` never
lets a traceback reach the user for bad input: VernierError and argument errors become one
line on stderr and a non-zero exit code.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import Sequence

from cable_vernier import __version__
from cable_vernier.core.errors import VernierError

from cable_vernier import commands
from cable_vernier.commands.common import UsageError


def command_modules() -> list:
    found = []
    for info in pkgutil.iter_modules(commands.__path__):
        module = importlib.import_module(f'{commands.__name__}.{info.name}')
        if hasattr(module, 'NAME') and hasattr(module, 'run'):
            found.append(module)
    return sorted(found, key=lambda m: m.NAME)


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog='cable-vernier', description='Cable length measurement for CDPR '
                    'with coloured marks and the Vernier principle.')
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', parser_class=Parser)
    sub.required = True
    for module in command_modules():
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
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
