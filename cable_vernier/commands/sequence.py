"""``cable-vernier sequence``: De Bruijn mark sequences, and checks of a given one."""
from __future__ import annotations

import argparse

from cable_vernier.commands.common import positive_int_arg, print_json
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.sequences import (de_bruijn, format_sequence, parse_sequence,
                                          window_repeats)

NAME = 'sequence'
HELP = 'generate or check a mark colour sequence'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--colors', '--colours', type=positive_int_arg, metavar='K',
                        help='number of mark colours (generate)')
    parser.add_argument('--window', type=positive_int_arg, metavar='N', required=True,
                        help='colours seen in a row that must identify a mark')
    parser.add_argument('--marks', type=positive_int_arg, metavar='M',
                        help='truncate to M marks (default the maximum, K^N + N - 1)')
    parser.add_argument('--check', metavar='COLOURS',
                        help='check this sequence (digits 1-9) instead of generating one')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


def run(args: argparse.Namespace) -> int:
    if args.check is not None:
        if args.colors is not None or args.marks is not None:
            raise ConfigError('--check', 'cannot be combined with --colors or --marks')
        try:
            seq = parse_sequence(args.check)
        except ValueError as exc:
            raise ConfigError('--check', str(exc)) from None
        if args.window > len(seq):
            raise ConfigError('--window', f'{args.window} exceeds the {len(seq)} marks')
        repeats = window_repeats(seq, args.window)
        result = {'valid': not repeats, 'length': len(seq), 'window': args.window,
                  'repeated': [{'window': list(r.window), 'marks': list(r.positions)}
                               for r in repeats]}
        if args.json:
            print_json(result)
        else:
            print(f'{len(seq)} marks, window {args.window}: '
                  + ('valid, every window unique' if not repeats else
                     f'INVALID, {len(repeats)} repeated windows'))
            for r in repeats:
                print(f'  {format_sequence(r.window)} at marks {list(r.positions)}')
        return 0 if not repeats else 1
    if args.colors is None:
        raise ConfigError('--colors', 'required to generate a sequence (or give --check)')
    try:
        seq = de_bruijn(args.colors, args.window, args.marks)
    except ValueError as exc:
        raise ConfigError('--marks', str(exc)) from None
    if args.json:
        print_json({'colors': args.colors, 'window': args.window, 'length': len(seq),
                    'sequence': seq})
    else:
        print(f'{len(seq)} marks, {args.colors} colours, window {args.window}:')
        print(format_sequence(seq))
    return 0
