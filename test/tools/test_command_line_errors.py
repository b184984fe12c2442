"""Bad ROS arguments to every executable, bad numbers to send_goal: one line, exit code 2.

The line names the bad value; no traceback, no hang, and rcl's own log lines held back.
"""
from __future__ import annotations

from pathlib import Path

from bag_fixtures import write_drive_bag
from process_harness import run_tool
import pytest

EXECUTABLES = ['nav200_driver', 'plc_bridge', 'configuration_controller', 'plant_simulator',
               'bag_play', 'send_goal']


def _one_line(done, *words: str) -> None:
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), done.stderr
    assert 'Traceback' not in done.stderr and '[rcl]' not in done.stderr


def _cases(tmp_path: Path) -> list[tuple[list[str], tuple[str, ...]]]:
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**:\n  ros__parameters: {k_v1: [unclosed\n')
    listed = tmp_path / 'list.yaml'
    listed.write_text('- a\n- b\n')
    return [
        (['--params-file', str(broken)], ("Couldn't parse params file", str(broken))),
        (['--params-file', str(listed)], ("Couldn't parse params file", str(listed))),
        (['--params-file', str(tmp_path / 'missing.yaml')],
         ('missing.yaml', 'Error opening YAML file')),
        (['-r', '__ns:=truck-1'], ("Couldn't parse remap rule", '__ns:=truck-1')),
        (['-r', '__node:=1st'], ("Couldn't parse remap rule", '__node:=1st')),
    ]


@pytest.mark.parametrize('executable', EXECUTABLES)
def test_bad_ros_arguments_give_one_line_and_exit_code_2(executable: str, tmp_path: Path):
    first = {'send_goal': ['0', '0', '0'],
             'bag_play': [str(write_drive_bag(tmp_path / 'bag', seconds=1.0).bag)]}.get(
        executable, [])
    for ros_args, words in _cases(tmp_path):
        done = run_tool(executable, *first, '--ros-args', *ros_args, timeout=30.0)
        _one_line(done, f'{executable}: error:', *words)


def test_bag_record_refuses_bad_ros_arguments_in_one_line(tmp_path: Path):
    done = run_tool('bag_record', '-o', str(tmp_path / 'bag'), '--ros-args', '-r',
                    '__ns:=truck-1', timeout=30.0)
    _one_line(done, 'bag_record: error:', '__ns:=truck-1')
    assert not (tmp_path / 'bag').exists()          # no empty bag left behind


@pytest.mark.parametrize('args, words', [
    (['0', '0', '0', '--timeout', 'nan'], 'argument --timeout: not a finite number: nan'),
    (['0', '0', '0', '--timeout', '0'], 'argument --timeout: must be > 0: 0'),
    (['0', '0', '0', '--fault-grace', 'inf'], 'argument --fault-grace: not a finite number'),
    (['nan', '0', '0'], 'argument x: not a finite number: nan'),
    (['0', '1e999', '0'], 'argument y: not a finite number: 1e999'),
    (['0', '0', 'north'], 'argument theta: not a number: north'),
    (['1', '2'], 'give X Y THETA (or --cancel)'),
])
def test_send_goal_refuses_bad_numbers_in_one_line(args: list[str], words: str):
    # Refused before any DDS: no controller is needed to see it, and nothing waits.
    _one_line(run_tool('send_goal', *args, timeout=30.0), 'send_goal: error:', words)
