"""The scenario runner's command line: a contract other tools rely on."""
import json
import subprocess

from process_harness import run_tool
import pytest

from forklift_nav.tools.scenario_cli import main

KEYS = {'final_pose', 'reached', 'time_to_goal', 'path_length', 'direction_switches'}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return run_tool('-m', 'forklift_nav.scenario', *args, timeout=120.0)


def test_json_output_has_the_contract_keys():
    out = run_cli('--start', '3', '3', '0', '--goal', '0', '0', '0', '--json')
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data.keys() >= KEYS
    assert len(data['final_pose']) == 3 and data['reached'] is True
    assert data['time_to_goal'] > 0 and data['path_length'] > 4.0
    assert isinstance(data['direction_switches'], int)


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
    (['--start', '1', 'x', '3', '--goal', '0', '0', '0'], 'invalid _finite value'),
    (['--start', '1', 'nan', '3', '--goal', '0', '0', '0'], 'not a finite number'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--k-v2', '12'], '1/T'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--law', 'pid'], 'invalid choice'),
    (['--start', '1', '1', '0', '--goal', '0', '0', '0', '--duration', '-3'], 'must be > 0'),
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


def test_plot_writes_a_png(tmp_path):
    png = tmp_path / 'run.png'
    out = run_cli('--start', '0', '0', '1.5708', '--goal', '0', '0', '0', '--duration', '15',
                  '--plot', str(png))
    assert out.returncode == 0, out.stderr
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'reached after' in out.stdout
