"""`bringup --drill`: the drill file's schema and refusals, and the figures, without DDS.

Every refusal is one line on stderr and exit code 2, before any process starts; the figures
are computed here on made-up records.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from process_harness import run_main, run_tool, running
import pytest

from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.tools import bringup
from forklift_nav.tools.drill import Drill, DrillError, DrillFault, KINDS, load_drill, parse_drill
from forklift_nav.tools.drill_figures import (
    Alarm,
    figures,
    Injection,
    max_acceleration,
    Record,
    Sample,
    table,
)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / 'config' / 'drills').glob('*.yaml'))
NODES = bringup.DRILL_NODES
RATE_MAX = NAV200_DRIVER['rate'].high


def refusal(tmp_path: Path, capsys, drill: str | None, *extra: str,
            goal: bool = True) -> str:
    """Run bringup's main with a drill file of this text; the one line it refuses with."""
    args = ['--namespace', f'/drill_refusal_{tmp_path.name}', '--log-dir', str(tmp_path)]
    if drill is not None:
        path = tmp_path / 'drill.yaml'
        path.write_text(drill)
        args += ['--drill', str(path)]
    args += ['--goal', '0', '0', '0'] if goal else []
    assert run_main(bringup.main, args + list(extra)) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('bringup: error: '), err
    assert not list(tmp_path.glob('*.log')), 'a node was started'
    return err


@pytest.mark.parametrize(('text', 'why'), [
    ('faults: [kind: pose_freeze', 'not YAML'),
    ('- {kind: pose_freeze, at: 1}', 'a mapping with one key, faults'),
    ('{}', 'a mapping with one key, faults'),
    ('faults: []\nextra: 1', 'a mapping with one key, faults'),
    ('faults: []', 'non-empty list'),
    ('faults: {kind: pose_freeze}', 'non-empty list'),
    ('faults: [3]', 'fault 1: must be a mapping'),
    ('faults: [{kind: meteor, at: 1}]', "kind must be one of pose_freeze"),
    ('faults: [{at: 1}]', 'kind must be one of'),
    ('faults: [{kind: pose_freeze}]', 'fault 1 (pose_freeze): missing field at'),
    ('faults: [{kind: pose_rate, at: 1}]', 'missing field hz'),
    ('faults: [{kind: pose_offset, at: 1, dx: 1, dy: 0}]', 'missing field dtheta'),
    ('faults: [{kind: kill, at: 1}]', 'missing field node'),
    ('faults: [{kind: pose_freeze, at: 1, speed: 2}]', 'unknown field speed'),
    ('faults: [{kind: kill, node: plc_bridge, at: 1, duration: 2}]', 'unknown field duration'),
    ('faults: [{kind: pose_freeze, at: -1}]', 'at must be >= 0 s, not -1'),
    ('faults: [{kind: pose_freeze, at: 1, duration: -2}]', 'duration must be > 0 s'),
    ('faults: [{kind: pose_freeze, at: 1, duration: 0}]', 'duration must be > 0 s'),
    ('faults: [{kind: kill, node: plc_bridge, at: 1, restart_after: -1}]',
     'restart_after must be >= 0 s'),
    ('faults: [{kind: pose_freeze, at: .nan}]', 'at must be finite'),
    ('faults: [{kind: pose_freeze, at: 1, duration: .inf}]', 'duration must be finite'),
    ('faults: [{kind: pose_offset, at: 1, dx: .inf, dy: 0, dtheta: 0}]', 'dx must be finite'),
    ('faults: [{kind: pose_freeze, at: "4"}]', "at must be a number, not '4'"),
    ('faults: [{kind: pose_freeze, at: true}]', 'at must be a number, not True'),
    (f'faults: [{{kind: pose_rate, at: 1, hz: {RATE_MAX + 1}}}]',
     f'outside [0.5, {RATE_MAX:g}] Hz, the range of rate'),
    ('faults: [{kind: pose_rate, at: 1, hz: 0}]', 'outside'),
    ('faults: [{kind: pose_offset, at: 1, dx: 500, dy: 0, dtheta: 0}]',
     'the range of drill.pose_offset_x'),
    ('faults: [{kind: pose_offset, at: 1, dx: 0, dy: 0, dtheta: 4}]', 'outside'),
    ('faults: [{kind: kill, node: rviz2, at: 1}]', "not 'rviz2'"),
    ('faults: [{kind: pause, node: bag_record, at: 1}]', "not 'bag_record'"),
    ('faults: [{kind: pause, node: [plc_bridge], at: 1}]', 'node must be one of'),
    ('faults: [{kind: kill, node: plant_simulator, at: 1}]', 'plant_simulator is the truck'),
    ('faults:\n  - {kind: pose_freeze, at: 1, duration: 3}\n  - {kind: pose_freeze, at: 3}',
     'fault 2 (pose_freeze) overlaps fault 1 (pose_freeze)'),
    ('faults:\n  - {kind: kill, node: plc_bridge, at: 1}\n'
     '  - {kind: pause, node: plc_bridge, at: 9, duration: 1}', 'overlaps fault 1'),
    ('faults: [{kind: pose_freeze, at: 100}]', 'after --timeout 90 s'),
    ('faults: [{kind: pose_freeze, at: standing}]', 'at: standing is for a pose_offset only'),
    ('faults: [{kind: pose_offset, at: soon, dx: 0, dy: 0, dtheta: 0}]',
     "at must be a number, not 'soon'"),
    ('faults: [{kind: pose_offset, at: 1, dx: 0, dy: 0, dtheta: 0, ramp: -1}]',
     'the range of drill.pose_offset_ramp'),
    ('faults: [{kind: pose_freeze, at: 1, ramp: 2}]', 'unknown field ramp'),
    ('faults:\n  - {kind: pose_offset, at: standing, dx: 0, dy: 0.1, dtheta: 0}\n'
     '  - {kind: pose_offset, at: 90, dx: 0, dy: 0.1, dtheta: 0}', 'overlaps fault 1'),
])
def test_a_bad_drill_file_is_refused_with_one_line(tmp_path, capsys, text, why) -> None:
    assert why in refusal(tmp_path, capsys, text)


def test_drill_options_that_cannot_go_together_are_refused(tmp_path, capsys) -> None:
    good = 'faults: [{kind: pose_freeze, at: 4, duration: 2}]'
    assert 'not with --real' in refusal(tmp_path, capsys, good, '--real')
    assert '--drill needs --goal' in refusal(tmp_path, capsys, good, goal=False)
    assert '--drill-report needs --drill' in refusal(tmp_path, capsys, None, '--drill-report',
                                                     str(tmp_path / 'r.json'))
    missing = tmp_path / 'none.yaml'
    assert run_main(bringup.main, ['--goal', '0', '0', '0', '--drill', str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'cannot read drill file' in err


def test_the_console_script_refuses_before_any_process_starts(tmp_path) -> None:
    ns = f'/drill_cli_{tmp_path.name}'
    path = tmp_path / 'drill.yaml'
    path.write_text('faults: [{kind: pause, node: plant_simulator, at: 4, duration: 2}]')
    done = run_tool('bringup', '--namespace', ns, '--goal', '0', '0', '0', '--drill', str(path),
                    '--log-dir', str(tmp_path), timeout=30.0)
    assert done.returncode == 2 and done.stdout == ''
    assert done.stderr.count('\n') == 1 and 'plant_simulator is the truck' in done.stderr
    assert running(f'__ns:={ns}') == '' and not list(tmp_path.glob('*.log'))


def test_the_parser_reads_every_kind_with_its_fields() -> None:
    drill = parse_drill('''
faults:
  - {kind: pause, node: configuration_controller, at: 30, duration: 2}
  - {kind: pose_freeze, at: 4.0, duration: 10.0}
  - {kind: pose_offset, at: 20, dx: 1.0, dy: -0.5, dtheta: 0.1}
  - {kind: pose_rate, at: 4, hz: 20, duration: 5}
  - {kind: nav200_unplug, at: 16, duration: 3}
  - {kind: plc_unplug, at: 18, duration: 1}
  - {kind: kill, node: plc_bridge, at: 25, restart_after: 2}
  - {kind: kill, node: nav200_driver, at: 27}
''', NODES)
    assert [f.at for f in drill.faults] == sorted(f.at for f in drill.faults)   # by onset
    by_kind = {f.label: f for f in drill.faults}
    assert by_kind['pose_freeze'] == DrillFault('pose_freeze', 4.0, duration=10.0)
    assert by_kind['pose_offset'] == DrillFault('pose_offset', 20.0, dx=1.0, dy=-0.5, dtheta=0.1)
    assert by_kind['pose_offset'].persistent and by_kind['pose_offset'].end is None
    assert by_kind['pose_rate'].hz == 20.0 and by_kind['pose_rate'].end == 9.0
    assert by_kind['kill plc_bridge'].end == 27.0 and not by_kind['kill plc_bridge'].persistent
    assert by_kind['kill nav200_driver'].persistent
    assert by_kind['pause configuration_controller'].end == 32.0
    assert all(type(v) is float for f in drill.faults for v in (f.at, f.dx, f.hz))
    assert drill.persistent and drill.last_onset == 30.0
    assert max(f.end for f in drill.faults if f.end is not None) == 32.0


def test_an_offset_may_grow_in_and_wait_for_the_truck_to_stand() -> None:
    drill = parse_drill('faults:\n'
                        '  - {kind: pose_offset, at: standing, dx: 0, dy: 0.06, dtheta: 0}\n'
                        '  - {kind: pose_freeze, at: 3, duration: 1}\n', NODES)
    (offset,) = [f for f in drill.faults if f.kind == 'pose_offset']
    assert offset.standing and offset.at == 0.0 and offset.persistent and offset.end is None
    ramped = parse_drill('faults: [{kind: pose_offset, at: 4, dx: 0.5, dy: 0, dtheta: 0, '
                         'ramp: 2, duration: 6}]', NODES).faults[0]
    assert (ramped.ramp, ramped.end, ramped.standing) == (2.0, 10.0, False)


def test_faults_on_different_switches_may_overlap_and_one_switch_may_be_reused() -> None:
    drill = parse_drill('''
faults:
  - {kind: pose_freeze, at: 4, duration: 2}
  - {kind: plc_unplug, at: 5, duration: 2}
  - {kind: pose_freeze, at: 6, duration: 1}
''', NODES)
    assert len(drill.faults) == 3 and not drill.persistent and drill.faults[-1].end == 7.0


@pytest.mark.parametrize('path', EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_the_shipped_drill_files_are_valid(path: Path) -> None:
    drill = load_drill(path, NODES)
    assert drill.faults and all(f.kind in KINDS for f in drill.faults)
    assert drill.persistent == path.stem.startswith(('pose_offset', 'pose_heading'))


def test_every_kind_has_a_shipped_example() -> None:
    assert {p.stem for p in EXAMPLES} >= set(KINDS)


def test_a_drill_error_is_a_value_error_of_one_line() -> None:
    with pytest.raises(DrillError, match='not YAML') as info:
        parse_drill('faults: [\n\n{', NODES, 'x.yaml')
    assert isinstance(info.value, ValueError) and '\n' not in str(info.value)


# --- the figures, on made-up records ------------------------------------------------------

def braking_record(onset: float = 4.0, v0: float = 1.5, decel: float = 1.5,
                   hold: float = 2.0, rate: float = 50.0) -> Record:
    """A truck along x at v0, braking at `decel` from onset + 0.1 s, then off again.

    It stands `hold` s, then accelerates at 1 m/s^2 to 1 m/s.
    """
    record = Record()
    x, v, t = 0.0, v0, 0.0
    stop_t = None
    while t < onset + 8.0:
        t += 1.0 / rate
        if t > onset + 0.1 and stop_t is None:
            v = max(0.0, v - decel / rate)
            if v == 0.0:
                stop_t = t
        elif stop_t is not None and t > stop_t + hold:
            v = min(1.0, v + 1.0 / rate)
        x += v / rate
        record.odom.append(Sample(t, 1000.0 + t, x, 0.0, 0.0, v, 0.0, 0.0))
    record.end = t
    return record


def test_figures_of_a_detected_stop_and_a_resumption() -> None:
    record = braking_record()
    record.alarms += [Alarm(2.5, 'nav200_driver', 'older, before the onset: not counted'),
                      Alarm(4.2, 'controller_status', 'stopped by fault: pose frozen')]
    record.modes += [(2.0, 'forward'), (11.5, 'reached')]
    fault = DrillFault('pose_freeze', 4.0, duration=2.0)
    drill = Drill((fault,))
    injection = Injection(fault, onset=4.0, cleared=6.0)
    figs = figures(drill, [injection], record, (20.0, 0.0, 0.0), (19.99, 0.0, 0.002), 'reached')
    row = figs['faults'][0]
    assert row['detected_after'] == pytest.approx(0.2)
    assert row['detected_by'] == 'controller_status: stopped by fault: pose frozen'
    assert row['alarm_before_onset'] is False          # 2.5 s is more than 1 s before
    record.alarms.append(Alarm(3.5, 'plc_bridge', 'still in trouble'))
    again = figures(drill, [injection], record, (20.0, 0.0, 0.0), None, 'reached')
    assert again['faults'][0]['alarm_before_onset'] and 'ERROR before' in table(again)
    # 0.1 s at 1.5 m/s, then 1.5^2 / (2 1.5) = 0.75 m of braking.
    assert row['moved_after_onset'] == pytest.approx(0.15 + 0.75, abs=0.06)   # sampled
    assert row['stood_after'] == pytest.approx(1.1, abs=0.03)
    assert row['resumed_after'] == pytest.approx(1.1 + 2.0 + 0.06, abs=0.04)
    assert row['max_accel'] == pytest.approx(1.5, abs=0.02)
    assert figs['max_accel'] == pytest.approx(1.5, abs=0.02)
    assert figs['as_expected'] and figs['final_error_xy'] == pytest.approx(0.01)
    assert figs['final_error_yaw'] == pytest.approx(0.002) and figs['reached_at'] == 11.5
    json.dumps(figs, allow_nan=False)
    text = table(figs)
    assert text.count('\n') == 1 + 1 and 'pose_freeze' in text and '0.20 s' in text


def test_a_persistent_fault_that_ends_reached_is_not_as_expected() -> None:
    record = braking_record()
    record.modes.append((9.0, 'reached'))
    fault = DrillFault('pose_offset', 4.0, dx=1.0)
    figs = figures(Drill((fault,)), [Injection(fault, onset=4.0)], record, (0, 0, 0), None,
                   'reached')
    row = figs['faults'][0]
    assert row['reached_after_onset'] and not figs['as_expected'] and figs['expected'] == 'stopped'
    assert row['detected_after'] is None and 'REACHED' in table(figs)
    assert figs['final_error_xy'] is None


def test_the_slip_angles_switch_is_not_counted_as_the_drives_acceleration() -> None:
    # Driving at 1 m/s while the yaw rate changes sign: the slip angle flips the velocity by
    # 0.2 rad at once; the forward speed and the turn stay as they were.
    samples = []
    for k in range(50):
        t = k * 0.02
        beta = 0.1 if t < 0.5 else -0.1
        samples.append(Sample(t, t, t, 0.0, 0.0, math.cos(beta), math.sin(beta), 0.0))
    a = max_acceleration(samples)
    assert a.with_slip == pytest.approx(2.0, abs=0.1)
    assert a.drive == pytest.approx(0.0, abs=1e-9) and a.along_track == pytest.approx(0.0)


def test_centripetal_acceleration_counts() -> None:
    # A circle of radius 2 m at 1 m/s: 0.5 m/s^2 towards the centre, constant speed.
    samples = [Sample(t, t, 0.0, 0.0, 0.5 * t, 1.0, 0.0, 0.5)
               for t in (k * 0.02 for k in range(30))]
    a = max_acceleration(samples)
    assert a.drive == pytest.approx(0.5) and a.with_slip == pytest.approx(0.5, abs=0.01)


def test_the_rate_that_arrived_is_measured_over_the_fault() -> None:
    record = braking_record()
    record.poses = [k * 0.1 for k in range(40)] + [4.0 + k * 0.04 for k in range(1, 76)]
    record.poses.sort()
    fault = DrillFault('pose_rate', 4.0, duration=3.0, hz=25.0)
    figs = figures(Drill((fault,)), [Injection(fault, onset=4.0, cleared=7.0)], record,
                   (0, 0, 0), None, 'timeout')
    row = figs['faults'][0]
    assert row['rate_measured'] == pytest.approx(25.0, rel=0.02)
    assert row['rate_before'] == pytest.approx(10.0, rel=0.06)
    assert '25 Hz asked, 25.0 Hz arrived' in table(figs) and not figs['as_expected']


def test_each_fault_is_judged_over_its_own_window() -> None:
    record = braking_record()
    record.alarms.append(Alarm(9.5, 'plc_bridge', 'port closed'))
    first = DrillFault('pose_freeze', 4.0, duration=1.0)
    second = DrillFault('plc_unplug', 9.0, duration=1.0)
    figs = figures(Drill((first, second)), [Injection(first, 4.0, 5.0),
                                            Injection(second, 9.0, 10.0)],
                   record, (0, 0, 0), None, 'reached')
    assert figs['faults'][0]['detected_after'] is None            # 9.5 is the next one's
    assert figs['faults'][1]['detected_after'] == pytest.approx(0.5)
