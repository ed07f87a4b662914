"""``cable-vernier can-layout``: the frame table comes from the DBC (read independently here
with cantools), for the shipped file and a replacement, and doc/can.md shows it verbatim."""
import json
from pathlib import Path

import cantools

from cable_vernier import cli
from cable_vernier.can.codec import default_dbc_path

ROOT = Path(__file__).resolve().parent.parent


def run(capsys, *argv):
    code = cli.main(['can-layout', *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_lists_every_signal_of_the_dbc(capsys):
    code, out, _ = run(capsys, '--json')
    assert code == 0
    rows = json.loads(out)['signals']
    db = cantools.database.load_file(default_dbc_path())
    expected = [(m.name, m.frame_id, m.length, s.name, s.start, s.length)
                for m in db.messages for s in m.signals]
    assert [(r['message'], r['id'], r['dlc'], r['signal'], r['start'], r['length'])
            for r in rows] == expected


def test_markdown_has_one_row_per_signal_and_the_ids(capsys):
    code, out, _ = run(capsys, '--markdown')
    assert code == 0
    db = cantools.database.load_file(default_dbc_path())
    signals = sum(len(m.signals) for m in db.messages)
    table = [line for line in out.splitlines() if line.startswith('| ')]
    assert len(table) == signals + len(db.messages) + 4   # two tables, header + rule each
    for m in db.messages:
        assert f'| {m.name} | 0x{m.frame_id:03X} + w | {m.length} |' in out
    text_code, text, _ = run(capsys)
    assert text_code == 0 and 'EncoderPosition' in text


def test_replacement_dbc_and_a_missing_one(capsys, tmp_path):
    from test_can_codec import REPLACEMENT
    path = tmp_path / 'mine.dbc'
    path.write_text(REPLACEMENT)
    code, out, _ = run(capsys, '--dbc', str(path), '--markdown')
    assert code == 0 and '| EncoderPosition | 0x100 + w | 3 |' in out
    assert '| DriveVelocityCommand | 0x140 + w | 2 |' in out and 'MSB 7, 16 bits' in out
    code, _, err = run(capsys, '--dbc', str(tmp_path / 'none.dbc'))
    assert code == 2 and 'dbc: no such file' in err


def test_the_can_page_shows_the_generated_table(capsys):
    _, out, _ = run(capsys, '--markdown')
    page = (ROOT / 'doc' / 'can.md').read_text(encoding='utf-8')
    block = page.split('<!-- generated: can-layout -->')[1]
    block = block.split('<!-- /generated: can-layout -->')[0]
    assert block.strip() == out.strip(), 'doc/can.md is stale: run `python test/test_docs.py`'
