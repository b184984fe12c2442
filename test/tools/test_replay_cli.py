"""Offline replay's command line, `python -m forklift_nav.replay`.

A bag's poses and goals through the controller library give back the recorded commands,
matched by stamp, to the last bit; other gains show how much they differ; bad bags and
parameters fail in one line with exit code 2.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import shutil

from bag_fixtures import NAMESPACE, recorded_run, write_drive_bag
from process_harness import run_tool
import pytest

from forklift_nav.bags.replay import load_params, replay, summary
from forklift_nav.tools.replay_cli import main, newest_bag

# Python code that makes `import rosbags` fail, as on a truck without it.
BLOCK_ROSBAGS = '''import sys
class _NoRosbags:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] == 'rosbags':
            raise ImportError(f'No module named {name!r}')
sys.meta_path.insert(0, _NoRosbags())
'''

FLOAT_PRECISION = 1e-12


@pytest.fixture(scope='module')
def drive_bag(tmp_path_factory: pytest.TempPathFactory):
    return write_drive_bag(tmp_path_factory.mktemp('replay') / 'drive', namespace=NAMESPACE)


def _report(*args: str) -> dict:
    done = run_tool('-m', 'forklift_nav.replay', *args, '--json')
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_replay_gives_the_recorded_commands(tmp_path: Path, storage: str) -> None:
    drive = write_drive_bag(tmp_path / 'drive', storage, namespace=NAMESPACE,
                            rosbag2_style=True)
    report = _report(str(drive.bag))
    assert report['namespace'] == NAMESPACE      # found without --namespace
    assert report['poses'] == len(drive.poses) and report['poses_refused'] == 0
    assert report['matched'] == len(drive.commands) == report['commands_computed']
    assert report['commands_recorded'] == len(drive.commands) + 1
    assert report['recorded_without_pose'] == 1  # the timer's stop answers no pose
    assert report['v_max'] == 0.0 and report['delta_max'] == 0.0
    assert report['v_rms'] == 0.0 and report['delta_rms'] == 0.0
    (goal,) = report['goals']
    assert goal['accepted'] and goal['t'] == pytest.approx(
        (drive.goal_ns - drive.start_ns) * 1e-9)
    assert drive.reached_ns is not None
    assert goal['reached_at'] == pytest.approx((drive.reached_ns - drive.start_ns) * 1e-9)
    assert goal['recorded_reached_at'] == pytest.approx(goal['reached_at'], abs=0.01)


def test_other_gains_show_how_much_the_commands_differ(drive_bag, tmp_path: Path) -> None:
    params_file = tmp_path / 'gains.yaml'
    params_file.write_text('/**/configuration_controller:\n'
                           '  ros__parameters:\n    k_v2: 6.0\n    law: nominal\n')
    report = _report(str(drive_bag.bag), '--params-file', str(params_file), '-p', 'k_v1=0.8')
    assert report['changed_params'] == {'k_v2': 6.0, 'law': 'nominal', 'k_v1': 0.8}
    assert report['matched'] == len(drive_bag.commands)
    assert report['v_max'] > 0.01 and report['delta_max'] > 0.01
    assert 0.0 < report['v_rms'] <= report['v_max']
    # The same through the library, and ROS's `:=` spelling.
    params, changed = load_params(None, ['k_v1:=0.8'])
    assert changed == {'k_v1': 0.8} and params['k_v2'] == 5.0
    text = summary(replay(drive_bag.bag, params, changed_params=changed))
    assert 'parameters k_v1=0.8' in text and 'matched by stamp' in text


def test_plot_draws_the_replay(drive_bag, tmp_path: Path) -> None:
    figure = tmp_path / 'figs' / 'replay.png'
    done = run_tool('-m', 'forklift_nav.replay', str(drive_bag.bag), '--plot', str(figure))
    assert done.returncode == 0, done.stderr
    assert 'matched by stamp' in done.stdout
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and figure.stat().st_size > 20_000


# --- bad input: one line on stderr, exit code 2 ------------------------------------------

def _damaged(tmp_path: Path, drive_bag, kind: str) -> list[str]:
    """Arguments for `main` that must be refused."""
    bag = tmp_path / 'bag'
    if kind in ('garbage', 'truncated', 'metadata', 'unclosed'):
        shutil.copytree(drive_bag.bag, bag)
        storage = next(bag.glob('*.mcap'))
        if kind == 'garbage':
            storage.write_bytes(b'not a bag at all' * 100)
        elif kind == 'truncated':
            data = storage.read_bytes()
            storage.write_bytes(data[:len(data) // 2])
        elif kind == 'metadata':
            (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2\n')
        else:
            (bag / 'metadata.yaml').unlink()
    elif kind == 'no pose':
        write_drive_bag(bag, namespace='/elsewhere', seconds=1.0)
        return [str(bag), '--namespace', '/truck1']
    elif kind == 'wrong type':
        write_drive_bag(bag, seconds=1.0, pose_type='sensor_msgs/msg/JointState')
        return [str(bag), '--namespace', '/']
    elif kind == 'empty dir':
        bag.mkdir()
    return [str(bag)]


@pytest.mark.parametrize('kind', ['missing', 'garbage', 'truncated', 'metadata', 'unclosed',
                                  'empty dir', 'no pose', 'wrong type'])
def test_bad_bags_fail_in_one_line(tmp_path: Path, drive_bag, kind: str, capsys) -> None:
    args = _damaged(tmp_path, drive_bag, kind)
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('python -m forklift_nav.replay: error:'), err
    if kind == 'unclosed':
        assert 'bag_record --recover' in err
    if kind == 'wrong type':
        assert 'sensor_msgs/msg/JointState' in err


@pytest.mark.parametrize('args, words', [
    (['-p', 'k_v9=1.0'], "no parameter 'k_v9'"), (['-p', 'k_v1=fast'], 'k_v1 must be a float'),
    (['-p', 'k_v1'], "-p wants NAME=VALUE, not 'k_v1'"), (['-p', 'k_v2=100.0'], 'k_v2'),
    (['-p', 'k_v2=[unclosed'], "-p k_v2: '[unclosed' is not a value"),
    (['-p', 'k_v2=.nan'], 'k_v2 must be finite'),
    (['--params-file', '/nonexistent.yaml'], 'params file /nonexistent.yaml: no such file'),
    (['--no-such-option'], 'unrecognized arguments'),
    (['--last', '/nonexistent'], 'give BAG or --last DIR')])
def test_bad_parameters_fail_in_one_line(drive_bag, args: list[str], words: str,
                                         capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([str(drive_bag.bag), *args])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and words in err, err


def test_a_broken_params_file_fails_in_one_line(drive_bag, tmp_path: Path) -> None:
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**/configuration_controller:\n  ros__parameters: [1, 2\n')
    done = run_tool('-m', 'forklift_nav.replay', str(drive_bag.bag), '--params-file', str(broken))
    assert done.returncode == 2 and f'params file {broken}: not YAML' in done.stderr
    assert done.stderr.count('\n') == 1, done.stderr


def test_a_partial_params_file_keeps_the_shipped_rest(tmp_path: Path) -> None:
    gains = tmp_path / 'gains.yaml'
    gains.write_text('/**:\n  ros__parameters:\n    k_v1: 0.4\n')
    params, changed = load_params(gains)
    assert changed == {'k_v1': 0.4} and params['k_v2'] == 5.0


# --- --last DIR: the newest bag of a folder that bringup --record fills -------------------

def test_last_replays_the_newest_bag(drive_bag, tmp_path: Path) -> None:
    bags = tmp_path / 'bags'
    bags.mkdir()
    (bags / 'notes.txt').write_text('not a bag')
    (bags / 'empty').mkdir()
    old = bags / 'rosbag2_2026_01_01-10_00_00'
    write_drive_bag(old, namespace='/old_truck', seconds=1.0)
    new = bags / 'rosbag2_2026_01_01-09_00_00'     # named earlier, written later
    shutil.copytree(drive_bag.bag, new)
    for path in old.iterdir():
        os.utime(path, (1_000_000_000, 1_000_000_000))
    assert newest_bag(bags) == new
    report = _report('--last', str(bags))
    assert report['namespace'] == NAMESPACE and report['matched'] == len(drive_bag.commands)


@pytest.mark.parametrize('make, words', [(False, 'no such directory'), (True, 'no bag in it')])
def test_last_without_a_bag_fails_in_one_line(tmp_path: Path, make: bool, words: str,
                                              capsys) -> None:
    folder = tmp_path / 'bags'
    if make:
        folder.mkdir()
    with pytest.raises(SystemExit) as exit_info:
        main(['--last', str(folder)])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count('\n') == 1 and words in err, err


def test_without_rosbags_replay_says_how_to_install_it(drive_bag) -> None:
    done = run_tool('-c', BLOCK_ROSBAGS + 'from forklift_nav.tools.replay_cli import main\n'
                    f'raise SystemExit(main([{str(drive_bag.bag)!r}]))')
    assert done.returncode == 2, done.stderr
    assert done.stderr.count('\n') == 1 and "pip install 'rosbags" in done.stderr, done.stderr


def test_a_damaged_bag_as_a_real_process(tmp_path: Path, drive_bag) -> None:
    args = _damaged(tmp_path, drive_bag, 'truncated')
    done = run_tool('-m', 'forklift_nav.replay', *args)
    assert done.returncode == 2
    assert done.stderr.count('\n') == 1 and 'Traceback' not in done.stderr, done.stderr


# --- the recorded live run ---------------------------------------------------------------

@pytest.mark.dds
def test_offline_replay_agrees_with_the_live_controller(tmp_path_factory) -> None:
    run = recorded_run(tmp_path_factory)
    report = _report(str(run.bag))
    answered = [s for s in run.published if s in run.commands]
    assert report['poses'] >= len(run.published) - 2
    assert report['matched'] >= len(answered) - 2 and report['matched'] > 60
    assert report['v_max'] <= FLOAT_PRECISION and report['delta_max'] <= FLOAT_PRECISION
    (goal,) = report['goals']
    assert goal['accepted'] and goal['reached_at'] is not None
    assert goal['recorded_reached_at'] == pytest.approx(goal['reached_at'], abs=0.2)
