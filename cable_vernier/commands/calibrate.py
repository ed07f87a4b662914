"""``cable-vernier calibrate BAG``: the sensor mounting offsets and mark print errors of a
winch, learned over a bag by the estimator (replayed as the node runs it), written as a
calibration file that the node loads (parameter ``calibration_file``)."""
from __future__ import annotations

import argparse
from dataclasses import replace
import math

from cable_vernier.bag.io import BagReader
from cable_vernier.calibration_file import write_calibration
from cable_vernier.commands.common import print_json
from cable_vernier.commands.replay import add_input_arguments, winch_setups
from cable_vernier.core.errors import ConfigError
from cable_vernier.core.estimator import EstimatorParams

NAME = 'calibrate'
HELP = ('learn the sensor mounting offsets and mark print errors from a bag and write them '
        'as a calibration file (YAML) for the node')
DEFAULTS = EstimatorParams()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_input_arguments(parser)
    parser.add_argument('--out', '-o', default='calibration.yaml', metavar='FILE',
                        help='calibration file to write (default calibration.yaml)')
    parser.add_argument('--sensor-offset-sigma', type=float,
                        default=DEFAULTS.sensor_offset_sigma, metavar='M',
                        help='prior standard deviation of each sensor offset when the '
                        'parameters turn learning off (default '
                        f'{DEFAULTS.sensor_offset_sigma})')
    parser.add_argument('--mark-error-sigma', type=float, default=DEFAULTS.mark_error_sigma,
                        metavar='M', help='prior standard deviation of each mark error when '
                        f'the parameters turn learning off (default {DEFAULTS.mark_error_sigma})')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


def run(args: argparse.Namespace) -> int:
    from cable_vernier.bag.replay import replay_open_bag
    for option, value in (('--sensor-offset-sigma', args.sensor_offset_sigma),
                          ('--mark-error-sigma', args.mark_error_sigma)):
        if not 0.0 < value <= 0.1:
            raise ConfigError(option, f'must be in (0, 0.1] m: {value}')
    with BagReader(args.bag) as bag:
        setups = winch_setups(args, bag)
        if len(setups) != 1:
            raise ConfigError('--winch', 'the bag has winches '
                              f'{", ".join(s.namespace for s in setups)}: name one')
        setup = setups[0]
        params = setup.params if setup.params is not None else EstimatorParams()
        if params.sensor_offset_sigma == 0.0 and params.mark_error_sigma == 0.0:
            params = replace(params, sensor_offset_sigma=args.sensor_offset_sigma,
                             mark_error_sigma=args.mark_error_sigma)
        setup.params = params
        report, runs = replay_open_bag(bag, [setup], None, 'mcap')
    calibration = runs[0].estimator.calibration
    if calibration.pairs == 0:
        raise ConfigError(args.bag, 'no pair of events to learn from (was the length ever '
                          'tracked?): no calibration written')
    write_calibration(args.out, calibration.to_dict(), winch=setup.namespace,
                      config=setup.config.name, bag=str(args.bag))
    winch = report['winches'][0]
    result = {'out': args.out, 'winch': setup.namespace, 'pairs': calibration.pairs,
              'refused': calibration.refused,
              'common_sigma': math.sqrt(calibration.common_variance),
              'sensor_offsets': calibration.sensor_offsets(),
              'mark_errors': calibration.mark_errors(),
              'rms': winch['rms'], 'max': winch['max']}
    if args.json:
        print_json(result)
        return 0
    print(f'{setup.namespace}: learned from {calibration.pairs} event pairs '
          f'({calibration.refused} refused); written to {args.out}')
    print_offsets(calibration.sensor_offsets(), calibration.mark_errors(),
                  math.sqrt(calibration.common_variance))
    return 0


def print_offsets(sensors: list[tuple[float, float]], marks: list[tuple[float, float]],
                  common_sigma: float | None = None) -> None:
    """The offsets and errors, mm +- sigma (also used by ``report --calibration``)."""
    print('sensor offsets o_k, mm:  ' + '  '.join(
        f'{k}: {1e3 * v:+.2f} ± {1e3 * s:.2f}' for k, (v, s) in enumerate(sensors, 1)))
    print('mark errors m_k1, mm:')
    for start in range(0, len(marks), 6):
        print('  ' + '  '.join(f'{j}: {1e3 * v:+.2f} ± {1e3 * s:.2f}'
                               for j, (v, s) in enumerate(marks[start:start + 6], start + 1)))
    if common_sigma is not None:
        print(f'their common shift (not observable, from the priors): ± '
              f'{1e3 * common_sigma:.2f} mm')
