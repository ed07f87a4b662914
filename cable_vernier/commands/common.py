"""Argument helpers shared by subcommands."""
from __future__ import annotations

import argparse
from fractions import Fraction
import json
import math
import sys
from typing import Any

from cable_vernier.config_file import load_config
from cable_vernier.core.config import WinchConfig, exact
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.sequences import parse_sequence


class UsageError(Exception):
    """A bad command line; the message names the argument."""


def length_arg(text: str) -> Fraction:
    """A length argument, kept exact (argparse type)."""
    try:
        return exact(text, 'length')
    except ConfigError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None


def positive_length_arg(text: str) -> Fraction:
    value = length_arg(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be positive: {text!r}')
    return value


def positive_int_arg(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be positive: {text!r}')
    return value


def positive_float_arg(text: str) -> float:
    """A finite positive number (durations, rates, speeds)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not 0 < value < math.inf:
        raise argparse.ArgumentTypeError(f'must be positive and finite: {text!r}')
    return value


def probability_arg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f'must be in [0, 1]: {text!r}')
    return value


def add_geometry_arguments(parser: argparse.ArgumentParser, marks: str = 'count') -> None:
    """--config FILE, or by hand: --marks K (or --sequence) --dc --dm (--height | --sensors)."""
    g = parser.add_argument_group('winch geometry (--config, or the values by hand)')
    g.add_argument('--config', metavar='FILE',
                   help='winch YAML (a path, or a name in config/ such as paper29)')
    if marks == 'count':
        g.add_argument('--marks', type=positive_int_arg, metavar='K', help='number of marks')
    g.add_argument('--sequence', metavar='COLOURS',
                   help='mark colours, e.g. 12312112213222323313111333212 (with --config: '
                        'that winch with these marks instead)')
    g.add_argument('--window', type=positive_int_arg, metavar='N',
                   help="colours in an identifying window (default 3, or the --config file's)")
    g.add_argument('--dc', type=positive_length_arg, metavar='M', help='mark spacing, m')
    g.add_argument('--dm', type=positive_length_arg, metavar='M', help='sensor spacing, m')
    g.add_argument('--height', type=positive_length_arg, metavar='M', help='mast height, m')
    g.add_argument('--sensors', type=positive_int_arg, metavar='S',
                   help='number of sensors (default floor(height/dm))')


def geometry_from_args(args: argparse.Namespace) -> WinchConfig:
    if args.config:
        for name in ('dc', 'dm', 'height', 'sensors', 'marks'):
            if getattr(args, name, None) is not None:
                raise ConfigError(f'--{name}', 'give either --config or the geometry, not both')
        config = load_config(args.config)
        if getattr(args, 'sequence', None):
            # The same winch with other marks: palette, mast and drum from the file.
            try:
                return config.with_sequence(args.sequence, args.window)
            except ConfigError as exc:
                key = {'cable.sequence': '--sequence', 'cable.window': '--window'}.get(
                    exc.key, exc.key)
                raise ConfigError(key, exc.message) from None
        return config
    for name in ('dc', 'dm'):
        if getattr(args, name) is None:
            raise ConfigError(f'--{name}', 'required without --config')
    if args.height is None and args.sensors is None:
        raise ConfigError('--height', 'give --height or --sensors (or --config)')
    if args.height is not None and args.dm > args.height:
        raise ConfigError('--dm', f'sensor spacing {float(args.dm)} exceeds the mast height '
                          f'{float(args.height)}')
    marks: Any
    if getattr(args, 'sequence', None):
        try:
            marks = parse_sequence(args.sequence)
        except ValueError as exc:
            raise ConfigError('--sequence', str(exc)) from None
        if getattr(args, 'marks', None) not in (None, len(marks)):
            raise ConfigError('--marks', f'{args.marks} does not match the {len(marks)} colours '
                              'of --sequence')
    elif getattr(args, 'marks', None) is not None:
        marks = args.marks
    else:
        raise ConfigError('--marks', 'give --marks, --sequence or --config')
    try:
        return WinchConfig.from_geometry(marks, args.dc, args.dm, height=args.height,
                                         sensors=args.sensors,
                                         window=3 if args.window is None else args.window)
    except ConfigError as exc:
        key = {'mast.sensors': '--sensors', 'mast.sensor_spacing': '--dm',
               'cable.sequence': '--sequence', 'cable.window': '--window',
               'cable.mark_spacing': '--dc', 'mast.height': '--height'}.get(exc.key, exc.key)
        raise ConfigError(key, exc.message) from None


def print_json(data: Any) -> None:
    json.dump(data, sys.stdout, indent=2)
    sys.stdout.write('\n')


def fmt(value: float, digits: int = 6) -> str:
    return f'{value:.{digits}g}'
