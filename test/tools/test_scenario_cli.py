"""The scenario runner's command line: a contract other tools rely on."""
import json
import subprocess

from process_harness import run_tool
import pytest

from forklift_nav.tools.scenario_cli import main

KEYS = {'final_pose', 'reached', 'time_to_reached', 'time_to_within_tolerance', 'path_length',
        'direction_switches', 'mode_times'}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return run_tool('-m', 'forklift_nav.scenario', *args, timeout=120.0)


def test_json_output_has_the_contract_keys():
    out = run_cli('--start', '3', '3', '0', '--goal', '0', '0', '0', '--json')
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data.keys() >= KEYS
    assert len(data['final_pose']) == 3 and data['reached'] is True
    assert 0 < data['time_to_within_tolerance'] < data['time_to_reached']
    assert data['path_length'] > 4.0 and isinstance(data['direction_switches'], int)
    assert sum(data['mode_times'].values()) == pytest.approx(60.0)
    assert data['mode_times']['reached'] == pytest.approx(60.0 - data['time_to_reached'])


def test_a_run_is_deterministic_for_a_seed(capsys):
    args = ['--start', '-1', '2', '0.4', '--goal', '1', '0', '0', '--json', '--seed', '7']
    main(args)
    first = capsys.readouterr().out
    main(args)
    assert capsys.readouterr().out == first
    main([*args[:-1], '8'])
    assert capsys.readouterr().out != first


def test_batch_prints_one_line_per_row_in_order(tmp_path, capsys):
    rows = ['sx,sy,stheta,gx,gy,gtheta,seed', '3,3,0,0,0,0,1', '-2,1,0.5,0,0,0,2',
            '0,0,1.5708,0,0,0,3']
    batch = tmp_path / 'runs.csv'
    batch.write_text('\n'.join(rows) + '\n')
    assert main(['--batch', str(batch), '--json', '--duration', '40']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3
    starts = [json.loads(line)['start'] for line in lines]
    assert starts == [[3.0, 3.0, 0.0], [-2.0, 1.0, 0.5], [0.0, 0.0, 1.5708]]


@pytest.mark.parametrize('args, words', [
    (['--start', '1', '2', '3'], 'give --start and --goal'),
    (['--start', '1', 'x', '3', '--goal', '0', '0', '0'], 'argument --start: not a number: x'),
    (['--start', '1', 'nan', '3', '--goal', '0', '0', '0'], 'not a finite number'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--k-v2', '12'], '1/T'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--law', 'pid'], 'invalid choice'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--noise-model', 'white'],
     "argument --noise-model: invalid choice: 'white'"),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--duration', '-3'], 'must be > 0'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--duration', '1e300'],
     'argument --duration: at most 3600 s: 1e300'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--seed', '-1'],
     'argument --seed: must be >= 0: -1'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--seed', '1.5'],
     'argument --seed: not an integer: 1.5'),
    (['--start', '1e300', '0', '0', '--goal', '0', '0', '0'],
     'start (1e+300, 0) is outside the workspace x [-50, 50], y [-50, 50] m'),
    (['--start', '0', '0', '0', '--goal', '0', '-51', '0'], 'goal (0, -51) is outside'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--params-file', '/no/such.yaml'],
     'params file /no/such.yaml: no such file'),
])
def test_bad_arguments_give_one_line_and_exit_code_2(args, words):
    out = run_cli(*args)
    assert out.returncode == 2
    assert words in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert 'Traceback' not in out.stderr


def test_a_bad_batch_file_gives_one_line_and_exit_code_2(tmp_path):
    bad = tmp_path / 'bad.csv'
    bad.write_text('x,y\n1,2\n')
    out = run_cli('--batch', str(bad))
    assert out.returncode == 2 and 'header must be' in out.stderr
    out = run_cli('--batch', str(tmp_path / 'missing.csv'))
    assert out.returncode == 2 and 'missing.csv' in out.stderr
    bad.write_text('sx,sy,stheta,gx,gy,gtheta,seed\n1,2,3,4,five,6,7\n')
    out = run_cli('--batch', str(bad))
    assert out.returncode == 2 and 'bad.csv:2' in out.stderr


@pytest.mark.parametrize('text, words', [
    ('/**/configuration_controller:\n  ros__parameters: {k_v1: [unclosed\n', 'not YAML at line'),
    ('- a list\n', 'not a list'),
    ('/**/configuration_controller:\n  ros__parameters: {k_v2: fast}\n',
     "k_v2 must be a float, not 'fast'"),
    ('/**/plant_simulator:\n  ros__parameters:\n    plant: {mass: -1.0}\n',
     'plant.mass = -1.0 is outside'),
    ('/**/plant_simulator:\n  ros__parameters: {noise_model: white}\n',
     'noise_model must be one of per-sample, bias'),
])
def test_a_bad_params_file_gives_one_line_naming_it(tmp_path, text, words):
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    out = run_cli('--start', '1', '1', '0', '--goal', '0', '0', '0', '--params-file', str(path))
    assert out.returncode == 2 and out.stdout == ''
    assert words in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_a_partial_params_file_replaces_only_what_it_sets(tmp_path, capsys):
    """The shipped values stay for the rest, also the plant's (no KeyError: 'k_v1')."""
    args = ['--start', '-1', '2', '0.4', '--goal', '1', '0', '0', '--json', '--duration', '20']
    assert main(args) == 0
    shipped = json.loads(capsys.readouterr().out)
    gains = tmp_path / 'gains.yaml'
    gains.write_text('/**/configuration_controller:\n  ros__parameters: {k_v1: 0.4}\n')
    assert main([*args, '--params-file', str(gains)]) == 0
    assert json.loads(capsys.readouterr().out) != shipped
    # The same value as the shipped one: the same run, to the bit.
    same = tmp_path / 'same.yaml'
    same.write_text('/**:\n  ros__parameters:\n    limits: {v_max: 1.5}\n'
                    '/**/plant_simulator:\n  ros__parameters:\n    plant: {mass: 1500.0}\n')
    assert main([*args, '--params-file', str(same)]) == 0
    assert json.loads(capsys.readouterr().out) == shipped


def test_the_noise_model_comes_from_the_flag_or_else_the_params_file(tmp_path, capsys):
    args = ['--start', '-1', '2', '0.4', '--goal', '1', '0', '0', '--json', '--duration', '20',
            '--no-slip']
    runs = {}
    for name, extra in [('default', []), ('per-sample', ['--noise-model', 'per-sample']),
                        ('bias', ['--noise-model', 'bias'])]:
        assert main([*args, *extra]) == 0
        runs[name] = json.loads(capsys.readouterr().out)
    assert runs['default'] == runs['per-sample'] != runs['bias']
    params = tmp_path / 'bias.yaml'
    params.write_text('/**/plant_simulator:\n  ros__parameters: {noise_model: bias}\n')
    assert main([*args, '--params-file', str(params)]) == 0
    assert json.loads(capsys.readouterr().out) == runs['bias']
    assert main([*args, '--params-file', str(params), '--noise-model', 'per-sample']) == 0
    assert json.loads(capsys.readouterr().out) == runs['per-sample']


def test_every_option_has_a_help_text():
    from forklift_nav.tools.scenario_cli import build_parser
    missing = [a.dest for a in build_parser()._actions if not a.help]
    assert missing == []


def test_a_row_outside_the_workspace_is_named(tmp_path):
    batch = tmp_path / 'runs.csv'
    batch.write_text('sx,sy,stheta,gx,gy,gtheta,seed\n0,0,0,1,0,0,1\n0,0,0,99,0,0,2\n')
    out = run_cli('--batch', str(batch))
    assert out.returncode == 2 and 'row 2: goal (99, 0) is outside the workspace' in out.stderr
    batch.write_text('sx,sy,stheta,gx,gy,gtheta,seed\n0,0,0,1,0,0,-4\n')
    out = run_cli('--batch', str(batch))
    assert out.returncode == 2 and 'runs.csv:2: seed must be >= 0' in out.stderr


def test_plot_writes_a_png(tmp_path):
    png = tmp_path / 'run.png'
    out = run_cli('--start', '0', '0', '1.5708', '--goal', '0', '0', '0', '--duration', '15',
                  '--plot', str(png))
    assert out.returncode == 0, out.stderr
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'reached after' in out.stdout
