"""The design subcommands in-process: JSON schemas, exit codes and one-line errors."""
import json

import pytest

from cable_vernier.cli import main


def run_json(capsys, *argv):
    code = main(list(argv) + ['--json'])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


CANDIDATE_KEYS = {'dm', 'sensors', 'rho_max', 'distinct', 'min_delta', 'min_count', 'mean',
                  'variance'}


def test_sequence_json(capsys):
    data = run_json(capsys, 'sequence', '--colors', '3', '--window', '4')
    assert {'colors', 'window', 'length', 'sequence'} <= set(data)
    assert data['length'] == len(data['sequence']) == 84
    assert set(data['sequence']) == {1, 2, 3}
    code = main(['sequence', '--check', '1231231', '--window', '3', '--json'])
    data = json.loads(capsys.readouterr().out)
    assert code == 1 and data['valid'] is False
    assert {tuple(r['window']) for r in data['repeated']} == {(1, 2, 3), (2, 3, 1)}


def test_events_json_paper29(capsys):
    data = run_json(capsys, 'events', '--config', 'paper29')
    assert {'sensors', 'distinct', 'rho_min', 'rho_max', 'delta_rho', 'mean', 'variance',
            'predicted_delta_rho'} <= set(data)
    assert (data['sensors'], data['distinct'], data['rho_min'], data['rho_max']) == (6, 150, 2, 68)
    values = [d['value'] for d in data['delta_rho']]
    assert values == sorted(values)
    assert data['delta_rho'][0] == {'value': 0.4, 'count': 142}
    assert set(values) <= set(data['predicted_delta_rho'])


def test_events_by_hand_matches_config(capsys):
    by_hand = run_json(capsys, 'events', '--marks', '29', '--dc', '2', '--dm', '2.4',
                       '--height', '15')
    assert by_hand['delta_rho'] == run_json(capsys, 'events', '--config', 'paper29')['delta_rho']


def test_optimize_json(capsys, tmp_path):
    plot = tmp_path / 'fig3.png'
    data = run_json(capsys, 'optimize', '--dc', '2', '--marks', '29', '--height', '15',
                    '--sensors', '6', '--top', '3', '--plot', str(plot))
    assert len(data['candidates']) == 3
    for c in data['candidates']:
        assert CANDIDATE_KEYS <= set(c)
        assert c['sensors'] == 6 and 15 / 7 < c['dm'] <= 2.5
    assert data['sweep']['values'] == 36          # 2.15 .. 2.50 by 0.01
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_optimize_reproduces_paper_dm_2_35(capsys):
    # dm 2.35 of section 5.2: 23 steps of 0.25, rank it in by narrowing the sweep.
    data = run_json(capsys, 'optimize', '--dc', '2', '--marks', '29', '--height', '15',
                    '--dm-min', '2.35', '--dm-max', '2.35', '--dm-step', '0.01')
    (c,) = data['candidates']
    assert (c['dm'], c['sensors'], c['min_delta'], c['min_count']) == (2.35, 6, 0.25, 23)
    assert {'value': 0.35, 'count': 140} in c['delta_rho']


def test_optimize_dc_sweep(capsys):
    data = run_json(capsys, 'optimize', '--marks', '29', '--height', '15', '--rho-max', '68',
                    '--sensors', '6', '--top', '5')
    assert data['mode'] == 'dc' and data['candidates']
    for c in data['candidates']:
        assert c['rho_max'] >= 68 and c['sensors'] == 6
        assert CANDIDATE_KEYS | {'dc'} <= set(c)


def test_report_json_and_figures(capsys, tmp_path):
    code = main(['report', '--config', 'paper29', '--out', str(tmp_path), '--json'])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    data = json.loads(captured.out)
    assert {'config', 'events', 'farey', 'dm_same_sensors', 'best_per_sensor_count',
            'dc_for_range', 'colours', 'figures', 'vernier_ratios'} <= set(data)
    # Section 5.2: dm/dc = 6/5 (dm 2.4) and 5/4 (dm 2.5) for 6 sensors.
    ratios = {v['dm_exact']: (v['p'], v['q'], v['sensors']) for v in data['vernier_ratios']}
    assert ratios['12/5'] == (6, 5, 6) and ratios['5/2'] == (5, 4, 6)
    assert data['events']['distinct'] == 150
    assert data['farey']['ok'] and data['farey']['ratio'] == '6/5'
    assert data['dm_same_sensors']['sensors'] == 6
    assert all(CANDIDATE_KEYS <= set(c) for c in data['dm_same_sensors']['best'])
    assert {c['sensors'] for c in data['best_per_sensor_count']} == set(range(2, 16))
    assert len(data['figures']) == 3
    for path in data['figures'].values():
        with open(path, 'rb') as f:
            assert f.read(8) == b'\x89PNG\r\n\x1a\n'
    assert 'report:' in captured.err            # progress goes to stderr


def test_report_text(capsys, tmp_path):
    assert main(['report', '--config', 'paper40', '--no-plots']) == 0
    out = capsys.readouterr().out
    assert '319 distinct event lengths' in out
    assert 'every observed Δρ is predicted' in out


@pytest.mark.parametrize('argv, names', [
    (['events', '--marks', '29', '--dc', '2', '--dm', '16', '--height', '15'], '--dm'),
    (['optimize', '--dc', '2', '--marks', '29', '--height', '15', '--dm-max', '16'],
     '--dm-max'),
    (['events', '--marks', '29', '--dc', '0', '--dm', '2.4', '--height', '15'], '--dc'),
    (['events', '--marks', '29', '--dc', '2', '--dm', '-2.4', '--height', '15'], '--dm'),
    (['optimize', '--dc', '2', '--marks', '29', '--height', '15', '--dm-step', '0'],
     '--dm-step'),
    (['optimize', '--dc', '2', '--marks', '29', '--height', '15', '--dm-min', '3',
      '--dm-max', '2'], '--dm-min'),
    (['events', '--sequence', '1231231', '--window', '3', '--dc', '2', '--dm', '2',
      '--height', '15'], '--sequence'),
    (['events', '--sequence', '12a', '--dc', '2', '--dm', '2', '--height', '15'],
     '--sequence'),
    (['sequence', '--check', '12x3', '--window', '3'], '--check'),
    (['optimize', '--dc', '2', '--marks', '29', '--height', '15', '--bogus'], '--bogus'),
    (['report', '--frobnicate'], '--frobnicate'),
    (['report', '--config', 'no_such_winch'], '--config'),
    (['optimize', '--marks', '29', '--height', '15'], '--dc'),
    (['optimize', '--dc', '2', '--marks', '29', '--height', '15', '--rank', 'best'],
     '--rank'),
])
def test_bad_arguments(capsys, argv, names):
    code = main(argv)
    captured = capsys.readouterr()
    assert code != 0
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert names in lines[0]
    assert 'Traceback' not in captured.err + captured.out
