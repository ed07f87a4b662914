"""``cable-vernier events``: the sensor-event table of eq. (4) and its Δrho distribution."""
from __future__ import annotations

import argparse

from cable_vernier.commands.common import (add_geometry_arguments, fmt, geometry_from_args,
                                           print_json)
from cable_vernier.core.events import EventTable

NAME = 'events'
HELP = 'sensor-event table of a winch geometry (eq. 4)'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_geometry_arguments(parser)
    parser.add_argument('--coincident', action='store_true',
                        help='also list the (mark, sensor) pairs that share a length')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


def predicted(config, table: EventTable) -> list[float] | None:
    """Farey prediction of the possible Δrho values, when the Farey module is present."""
    try:
        from cable_vernier.core.farey import predict_deltas
    except ImportError:
        return None
    return [float(v) for v in predict_deltas(table.dc, table.dm, table.sensors, table.marks)]


def run(args: argparse.Namespace) -> int:
    config = geometry_from_args(args)
    table = EventTable.from_config(config)
    result = table.summary()
    prediction = predicted(config, table)
    if prediction is not None:
        result['predicted_delta_rho'] = prediction
    if args.coincident:
        result['coincidences'] = [{'rho': float(c.rho), 'pairs': [list(p) for p in c.pairs]}
                                  for c in table.coincidences()]
    if args.json:
        print_json(result)
        return 0
    print(f'{config.cable.marks} marks every {fmt(float(table.dc))} m, {table.sensors} sensors '
          f'every {fmt(float(table.dm))} m')
    print(f'{table.count} distinct event lengths from {fmt(float(table.rho_min))} to '
          f'{fmt(float(table.rho_max))} m; {result["coincident"]} coincident pairs')
    print(f'Δrho mean {table.mean_delta:.5f} m, sample variance {table.variance_delta:.5f} m²')
    print(f'{"Δrho (m)":>10}  count')
    for d in table.deltas():
        print(f'{fmt(float(d.value)):>10}  {d.count}')
    if prediction is not None:
        print('Farey prediction of possible Δrho: '
              + ', '.join(fmt(v) for v in prediction))
    if args.coincident:
        for c in table.coincidences():
            pairs = ', '.join(f'(mark {a}, sensor {b})' for a, b in c.pairs)
            print(f'  rho {fmt(float(c.rho))}: {pairs}')
    return 0
