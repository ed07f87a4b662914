"""``cable-vernier init-cost`` in-process: JSON schema, methods, errors, plot."""
import json

from cable_vernier.cli import main

SEQ = '12312112213222323313111333212'
GEOMETRY = ['--sequence', SEQ, '--dc', '2', '--dm', '1.6', '--sensors', '6']


def run_json(capsys, *argv):
    assert main(['init-cost', *argv, '--json']) == 0
    return json.loads(capsys.readouterr().out)


def test_schema_and_elimination(capsys):
    out = run_json(capsys, *GEOMETRY, '--rho-min', '20', '--rho-max', '22', '--step', '0.1')
    assert set(out) == {'trials', 'identified', 'wrong', 'unidentified', 'distance',
                        'events'}
    assert set(out['distance']) == {'mean', 'variance', 'min', 'max'}
    assert set(out['events']) == {'mean', 'max'}
    assert out['trials'] == 21 and out['identified'] == 21 and out['wrong'] == 0
    # The worked example's initial length 21.5 is identified 0.9 m lower (20.6): the
    # distance of every start in 20..22 is at least the way to its first event.
    assert 0 < out['distance']['min'] <= out['distance']['mean'] <= out['distance']['max']


def test_robust_noisy_with_trials_and_model(capsys):
    out = run_json(capsys, '--config', 'paper29', '--rho-min', '20', '--rho-max', '30',
                   '--step', '0.5', '--method', 'robust', '--misread', '0.05', '--miss',
                   '0.05', '--spurious', '0.01', '--trials', '2', '--seed', '4')
    assert out['trials'] == 42 and out['wrong'] == 0
    # On data with 20% misreads, a model told the data are clean is misled (like the
    # paper's elimination); the same data with the right model: no wrong length.
    data = ['--config', 'paper29', '--rho-min', '20', '--rho-max', '30', '--step', '0.5',
            '--method', 'robust', '--misread', '0.2']
    strict = run_json(capsys, *data, '--model-misread', '0', '--model-miss', '0',
                      '--model-spurious', '0')
    right = run_json(capsys, *data)
    assert strict['wrong'] + strict['unidentified'] > 0
    assert right['wrong'] == 0 and right['identified'] >= 0.9 * right['trials']


def test_jobs_give_the_same_result(capsys):
    argv = ['--config', 'paper29', '--rho-min', '20', '--rho-max', '30', '--step', '0.05',
            '--method', 'robust', '--misread', '0.05', '--miss', '0.05', '--trials', '1']
    one = run_json(capsys, *argv)
    two = run_json(capsys, *argv, '--jobs', '2')
    assert one == two


def test_bad_arguments_exit_2(capsys):
    assert main(['init-cost', '--config', 'paper29', '--rho-max', '500']) == 2
    assert 'rho-max' in capsys.readouterr().err
    assert main(['init-cost', '--config', 'paper29', '--model-misread', '0.1']) == 2
    assert main(['init-cost', '--config', 'paper29', '--method', 'robust',
                 '--prior-offset', '3']) == 2
    assert main(['init-cost', '--config', 'paper29', '--misread', '2']) == 2


def test_plot(tmp_path, capsys):
    path = tmp_path / 'fig4.png'
    assert main(['init-cost', '--config', 'paper29', '--rho-min', '10', '--rho-max', '12',
                 '--step', '0.1', '--plot', str(path)]) == 0
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_alpha_curve(tmp_path, capsys):
    path = tmp_path / 'alpha.png'
    assert main(['init-cost', '--config', 'paper29', '--rho-min', '20', '--rho-max', '40',
                 '--step', '1', '--method', 'robust', '--misread', '0.05', '--miss', '0.05',
                 '--alphas', '1e-2,1e-8', '--json', '--plot', str(path)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r['alpha'] for r in rows] == [1e-2, 1e-8]
    # A stricter alpha never declares sooner on the same streams.
    assert rows[1]['distance']['mean'] >= rows[0]['distance']['mean']
    assert path.read_bytes()[:4] == b'\x89PNG'
    assert main(['init-cost', '--config', 'paper29', '--alphas', '1e-3']) == 2


def test_warm_start_rule_flags(capsys):
    # Clean data: the default conditional check leaves a correct prior no say; turning it
    # off (--prior-confirm 1) with a more trusted prior makes the same streams faster.
    argv = [*GEOMETRY, '--rho-min', '20', '--rho-max', '30', '--step', '0.25', '--method',
            'robust', '--prior-offset', '0', '--prior-sigma', '0.5']
    cold = run_json(capsys, *GEOMETRY, '--rho-min', '20', '--rho-max', '30', '--step', '0.25',
                    '--method', 'robust')
    default = run_json(capsys, *argv)
    mixture = run_json(capsys, *argv, '--prior-confirm', '1', '--prior-outlier', '1e-5')
    assert default['distance'] == cold['distance']
    assert mixture['wrong'] == 0 and mixture['identified'] == mixture['trials']
    assert mixture['distance']['mean'] < 0.8 * cold['distance']['mean']
