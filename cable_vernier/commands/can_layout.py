"""``cable-vernier can-layout``: the CAN frame layout of a DBC file, as a table."""
from __future__ import annotations

import argparse
from typing import Any

from cable_vernier.can.codec import CanCodec, WINCH_ID_SPAN
from cable_vernier.commands.common import print_json

NAME = 'can-layout'
HELP = 'CAN frame layout of the DBC file the bridge uses (a table, Markdown or JSON)'
COLUMNS = ('message', 'ID (winch 0)', 'DLC', 'sender', 'signal', 'bits', 'type', 'scale',
           'range', 'unit', 'meaning')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--dbc', metavar='FILE',
                        help='DBC file (default: the one the mapping names)')
    parser.add_argument('--mapping', metavar='FILE',
                        help='DBC mapping YAML (default: the shipped '
                        'config/cable_vernier_mapping.yaml)')
    parser.add_argument('--markdown', action='store_true', help='a Markdown table')
    parser.add_argument('--json', action='store_true', help='machine-readable output')


def number(value: Any) -> str:
    if value is None:
        return ''
    value = float(value)
    return str(int(value)) if value.is_integer() else f'{value:g}'


def layout(codec: CanCodec) -> list[dict[str, Any]]:
    """One row per signal of the bridge's messages, in DBC order."""
    rows = []
    for message in codec.database.messages:
        if message.name not in codec.dbc_names:
            continue
        for signal in message.signals:
            meaning = signal.comment or ''
            if signal.choices:
                meaning = (meaning + ' ' if meaning else '') + ', '.join(
                    f'{k} = {v}' for k, v in signal.choices.items())
            rows.append({
                'message': message.name, 'id': message.frame_id,
                'extended': message.is_extended_frame, 'dlc': message.length,
                'sender': ', '.join(message.senders), 'signal': signal.name,
                'start': signal.start, 'length': signal.length,
                'byte_order': signal.byte_order, 'signed': signal.is_signed,
                'scale': signal.scale, 'offset': signal.offset, 'minimum': signal.minimum,
                'maximum': signal.maximum, 'unit': signal.unit or '', 'meaning': meaning,
                'message_comment': message.comment or ''})
    return rows


def bits(row: dict[str, Any]) -> str:
    """Payload bits of a signal: 'a..b' (little-endian), or its MSB and length (big-endian)."""
    if row['byte_order'] == 'big_endian':
        return f'MSB {row["start"]}, {row["length"]} bits'
    if row['length'] == 1:
        return str(row['start'])
    return f'{row["start"]}..{row["start"] + row["length"] - 1}'


def cells(row: dict[str, Any]) -> list[str]:
    ident = f'0x{row["id"]:0{8 if row["extended"] else 3}X} + w'
    kind = ('int' if row['signed'] else 'uint') + str(row['length']) + \
        (' BE' if row['byte_order'] == 'big_endian' else '')
    scale = number(row['scale']) + (f' + {number(row["offset"])}' if row['offset'] else '')
    limits = '' if row['minimum'] is None and row['maximum'] is None else \
        f'{number(row["minimum"])} .. {number(row["maximum"])}'
    return [row['message'], ident, str(row['dlc']), row['sender'], row['signal'],
            bits(row), kind, scale, limits, row['unit'],
            row['meaning'].replace('|', '/')]


def run(args: argparse.Namespace) -> int:
    codec = CanCodec(args.dbc, args.mapping)
    rows = layout(codec)
    if args.json:
        print_json({'dbc': codec.path, 'winch_ids': WINCH_ID_SPAN,
                    'counter_modulus': codec.counter_modulus, 'signals': rows})
        return 0
    table = [cells(r) for r in rows]
    if args.markdown:
        print('| ' + ' | '.join(COLUMNS) + ' |')
        print('|' + ' --- |' * len(COLUMNS))
        previous = None
        for row, cell in zip(rows, table):
            if row['message'] == previous:
                cell[:4] = ['', '', '', '']   # one message's rows read as a group
            previous = row['message']
            print('| ' + ' | '.join(cell) + ' |')
        print()
        print(f'Winch w (0..{WINCH_ID_SPAN - 1}) uses ID base + w. Bits count from bit 0 of '
              'byte 0, little-endian (Intel) unless marked BE; physical value = raw × scale '
              '+ offset; a frame with another DLC or a value outside the range is dropped.')
        print()
        print('| message | meaning |')
        print('| --- | --- |')
        for name in dict.fromkeys(r['message'] for r in rows):
            comment = next(r['message_comment'] for r in rows if r['message'] == name)
            print(f'| {name} | {comment.replace("|", "/")} |')
        return 0
    shown = [c[:-1] for c in table]
    widths = [max(len(COLUMNS[i]), *(len(r[i]) for r in shown)) for i in range(len(COLUMNS) - 1)]
    print(f'{codec.path}: winch w (0..{WINCH_ID_SPAN - 1}) uses ID base + w')
    print('  '.join(h.ljust(w) for h, w in zip(COLUMNS, widths)).rstrip())
    for r in shown:
        print('  '.join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    return 0
