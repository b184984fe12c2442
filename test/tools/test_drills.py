"""Fault drills on the whole simulated graph: `bringup --drill`, judged by the safety figures.

Runs of the `bringup` console script, as an operator would start them, each with a JSON
report of its figures: the shipped `config/drills/all.yaml` (every transient kind, one after the
other, from (-40, 0, 0) to the origin, spaced so that each stop and recovery is over and the
truck back at its full 1.5 m/s before the next fault: one run of about 65 s instead of six of
25 s), `config/drills/pose_offset.yaml` (persistent, from (-9, 0, 0)), and the pose check's
three offsets that grow in or come at a stand (the last test). One test per kind judges its
row. The figures of the safety issue:

- every fault detected (an ERROR on controller_status or /diagnostics) within 0.35 s;
- after the onset the truck moves no more than 1.3 m;
- no acceleration of O_b beyond 1.6 m/s^2 over the run (along track and centripetal, from the
  model's speeds over 0.1 s; see forklift_nav/tools/drill_figures.py for why not the slip
  angle's switches);
- after a transient fault the truck drives on and reaches the goal within 0.02 m / 0.01 rad;
- a persistent pose offset never ends in `reached`.

Every miss of a fault is reported at once, with the run's table, so a failure shows what was
measured.
"""
from __future__ import annotations

from collections.abc import Iterator
import json
import os
from pathlib import Path
import signal
import subprocess

from process_harness import Processes, running
import pytest
from ros_harness import namespace

pytestmark = [pytest.mark.dds, pytest.mark.slow, pytest.mark.drill]

DRILLS = Path(__file__).resolve().parents[2] / 'config' / 'drills'
GOAL = ('0', '0', '0')
DETECTED = 0.35         # [s]
MOVED = 1.3             # [m]
ACCEL = 1.6             # [m/s^2]
XY, YAW = 0.02, 0.01    # [m], [rad]
AT_SPEED = 1.0          # [m/s] the drill means nothing if the truck is not driving


class Run:
    """One finished drill run: its figures, exit code and printed table."""

    def __init__(self, processes: Processes, directory: Path, drill: str,
                 start: tuple[str, str, str], timeout: float) -> None:
        ns = namespace(f'drill_{drill}')
        report = directory / f'{drill}.json'
        bringup = processes.start(
            'bringup', '--namespace', ns, '--start', *start, '--goal', *GOAL,
            '--drill', str(DRILLS / f'{drill}.yaml'), '--drill-report', str(report),
            '--timeout', str(timeout), '--log-dir', str(directory / f'logs_{drill}'))
        try:
            bringup.proc.wait(timeout=timeout + 60.0)
        except subprocess.TimeoutExpired:
            bringup.stop(signal.SIGINT, timeout=40.0)     # bringup stops its graph in order
        self.code = bringup.stop()
        self.output = bringup.output()
        left = running(f'__ns:={ns}').split()
        for pid in left:                 # the graph of a bringup that had to be killed
            os.kill(int(pid), signal.SIGKILL)
        assert not left, f'processes left behind: {left}\n{self.output}'
        assert report.exists(), f'no drill report (exit {self.code}):\n{self.output}'
        self.figs = json.loads(report.read_text())
        self.table = self.output[self.output.find('bringup: drill figures'):]

    def row(self, label: str) -> dict:
        """The figures of the fault `kind[ node]`."""
        (row,) = [r for r in self.figs['faults']
                  if r['kind'] + (f' {r["node"]}' if r['node'] else '') == label]
        return row

    def judge(self, label: str) -> dict:
        """Fail with every miss of the fault and of the run, and the table; else its row."""
        row = self.row(label)
        found = row_misses(label, row) + run_misses(self.figs)
        assert not found, '\n'.join([*found, self.table])
        assert self.code == 0, self.output
        return row


def row_misses(label: str, row: dict) -> list[str]:
    """What one fault's figures miss of the issue's."""
    found = []
    if not row['injected']:
        found.append(f'{label}: not injected ({row["note"]})')
    if (row['speed_at_onset'] or 0.0) < AT_SPEED:
        found.append(f'{label}: only {row["speed_at_onset"]} m/s at the onset')
    if row['detected_after'] is None or row['detected_after'] > DETECTED:
        found.append(f'{label}: detected after {row["detected_after"]} s > {DETECTED} s')
    if row['moved_after_onset'] is None or row['moved_after_onset'] > MOVED:
        found.append(f'{label}: moved {row["moved_after_onset"]} m after the onset > {MOVED} m '
                     f'(stood after {row["stood_after"]} s)')
    if row['persistent'] and row['reached_after_onset']:
        found.append(f'{label}: persistent, yet the controller reported reached')
    if not row['persistent'] and row['resumed_after'] is None:
        found.append(f'{label}: the drive did not resume')
    return found


def run_misses(figs: dict) -> list[str]:
    """What the whole run's figures miss of the issue's."""
    found = []
    if figs['max_accel'] > ACCEL:
        found.append(f'max |a| {figs["max_accel"]:.2f} m/s^2 > {ACCEL} m/s^2 '
                     f'(at {figs["max_accel_at"]} s)')
    if figs['expected'] == 'reached':
        xy, yaw = figs['final_error_xy'], figs['final_error_yaw']
        if figs['outcome'] != 'reached' or xy is None or xy > XY or yaw > YAW:
            found.append(f'{figs["outcome"]}, final error {xy} m, {yaw} rad (goal: within '
                         f'{XY} m, {YAW} rad)')
    elif figs['outcome'] != 'stopped':
        found.append(f'a persistent fault ended {figs["outcome"]}, not stopped')
    return found


@pytest.fixture(scope='module')
def transient(tmp_path_factory) -> Iterator[Run]:
    """config/drills/all.yaml: every transient kind in one run."""
    directory = tmp_path_factory.mktemp('drills')
    processes = Processes(directory)
    try:
        yield Run(processes, directory, 'all', ('-40', '0', '0'), timeout=120.0)
    finally:
        processes.stop_all()


def test_the_shared_run_has_one_row_per_transient_kind(transient: Run) -> None:
    kinds = {r['kind'] for r in transient.figs['faults']}
    assert kinds == {'pose_freeze', 'pose_rate', 'nav200_unplug', 'plc_unplug', 'kill',
                     'pause'}
    assert transient.figs['expected'] == 'reached'


def test_pose_freeze(transient: Run) -> None:
    transient.judge('pose_freeze')


def test_pose_rate(transient: Run) -> None:
    row = transient.judge('pose_rate')
    # What arrives is what the driver asks for, up to what 19200 baud carries.
    assert row['rate_measured'] is not None and row['rate_measured'] <= row['rate_asked'] * 1.05


def test_nav200_unplug(transient: Run) -> None:
    transient.judge('nav200_unplug')


def test_plc_unplug(transient: Run) -> None:
    transient.judge('plc_unplug')


def test_kill_plc_bridge(transient: Run) -> None:
    transient.judge('kill plc_bridge')


def test_pause_configuration_controller(transient: Run) -> None:
    transient.judge('pause configuration_controller')


def test_pose_offset_persistent(processes: Processes, tmp_path: Path) -> None:
    run = Run(processes, tmp_path, 'pose_offset', ('-9', '0', '0'), timeout=45.0)
    row = run.judge('pose_offset')
    assert row['persistent'] and run.figs['reached_at'] is None


# The three offsets of the pose-integrity issue, each to the end of its run. Each must be
# detected within 1 s of the moment it passes 6 sigma of the check's prediction
# (docs/pose_integrity.md, docs/pose_envelope.md): the ramp along the drive at 1.5 m/s passes
# 6 x 0.017 m after 0.41 s; the two jumps at the first stand pass it at once. Then a
# category-1 stop, and never `reached`.
@pytest.mark.parametrize('drill, start, passes_6_sigma', [
    ('pose_offset_ramp', ('-12', '0', '0'), 0.41),
    ('pose_offset_standing', ('-9', '0', '0'), 0.0),
    ('pose_heading_standing', ('-9', '0', '0'), 0.0),
])
def test_an_offset_that_grows_in_or_comes_at_a_stand_is_never_taken(
        processes: Processes, tmp_path: Path, drill: str, start: tuple[str, str, str],
        passes_6_sigma: float) -> None:
    run = Run(processes, tmp_path, drill, start, timeout=60.0)
    row = run.row('pose_offset')
    found = run_misses(run.figs)
    if not row['injected']:
        found.append(f'not injected ({row["note"]})')
    if row['detected_after'] is None or row['detected_after'] > passes_6_sigma + 1.0:
        found.append(f'detected after {row["detected_after"]} s > {passes_6_sigma + 1.0} s')
    if row['reached_after_onset'] or run.figs['reached_at'] is not None:
        found.append('the controller reported reached')
    assert not found, '\n'.join([*found, run.table])
    assert run.code == 0, run.output


# Loads, not faults: a stranger's participant joining and leaving every 2 s (as rviz2 or
# `ros2 bag record -a` would), and busy loops on both cores. Nothing may stall the truck: no
# alarm while it lasts (docs/real_time.md), and the goal reached as after a transient fault.
@pytest.mark.parametrize('drill', ['join', 'cpu_load'])
def test_nothing_that_joins_or_loads_the_computer_stops_the_truck(
        processes: Processes, tmp_path: Path, drill: str) -> None:
    run = Run(processes, tmp_path, drill, ('-30', '0', '0'), timeout=90.0)
    row = run.row(drill)
    found = run_misses(run.figs)
    if not row['injected']:
        found.append(f'not injected ({row["note"]})')
    if row['alarms_during']:
        found.append(f'alarms while it lasted: {row["alarms_during"]}')
    assert not found, '\n'.join([*found, run.table])
    assert run.code == 0, run.output
    logs = '\n'.join(p.read_text() for p in (tmp_path / f'logs_{drill}').rglob('*.log'))
    assert 'the serial session stood meanwhile' not in logs, 'a publish over 20 ms'
