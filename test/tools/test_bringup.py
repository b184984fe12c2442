"""`bringup` as a new user runs it: the README's main job, its refusals, its stalls, its plot.

The main job (`bringup --start .. --goal .. --record DIR --plot F`) is run twice into the same
directories, as the console script: each run keeps its own logs and its own bag, the bag holds
the goal (so that its offline replay drives as the run did), and the console shows progress
timed from the goal. A node that does not come up is named on the console with the end of its
log. The command line's own errors are one line and exit code 2 before anything starts. The
plot, the run's trace and the observer that bringup and its drills share are checked without
DDS.
"""
from __future__ import annotations

from collections.abc import Callable
from datetime import datetime
import os
from pathlib import Path
import re
import shutil
import stat
import subprocess
import tracemalloc
from types import SimpleNamespace
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from manual_clock import ManualClock
from nav_msgs.msg import Odometry
from process_harness import Processes, run_main, run_tool, running
import pytest

from forklift_nav.bags import find_topic, open_bag, read_messages, TYPESTORE
from forklift_nav.bags.replay import replay
from forklift_nav.core.drive_joints import DriveJoints, DriveState
from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.health import ERROR, OK, WARN
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.ros.messages import drive_command_message, drive_feedback_message, pose_message
from forklift_nav.sim.scenario import run_scenario
from forklift_nav.tools import bringup
from forklift_nav.tools.drill_figures import Alarm
from forklift_nav.tools.drill_run import DrillRecorder
from forklift_nav.tools.graph_observer import Observer, RunTrace
from forklift_nav.tools.plots import mode_segments, plot_runs, runs_figure, TIME_LABEL
from forklift_nav.tools.truck_graph import free_path, new_run_dir, run_name

ROOT = Path(__file__).resolve().parents[2]


# --- the command line's own errors ---------------------------------------------------------

def refusal(tmp_path: Path, capsys, *args: str) -> str:
    """Run bringup's main with these arguments; the one line it refuses with."""
    logs = tmp_path / 'logs'
    code = run_main(bringup.main, ['--namespace', f'/refusal_{tmp_path.name}',
                                   '--log-dir', str(logs), *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count('\n') == 1 and err.startswith('bringup: error: '), err
    assert not logs.exists(), 'a run was started'
    return err


@pytest.mark.parametrize(('args', 'why'), [
    (['--goal', 'nan', '0', '0'], '--goal nan 0 0: X must be a finite number, not nan'),
    (['--goal', '0', '0', 'inf'], 'THETA must be a finite number, not inf'),
    (['--start', '0', 'inf', '0'], '--start 0 inf 0: Y must be a finite number'),
    (['--goal', '0', '0', '0', '--timeout', '0'], '--timeout must be a positive number'),
    (['--startup-timeout', 'nan'], '--startup-timeout must be a positive number'),
    (['--plot', 'run.png'], '--plot needs --goal'),
    (['--goal', '0', '0', '0', '--plot', 'run.txt'], 'must end in .png, .svg, .pdf'),
])
def test_bad_numbers_and_options_are_refused(tmp_path, capsys, args, why) -> None:
    assert why in refusal(tmp_path, capsys, *args)


@pytest.mark.parametrize(('text', 'why'), [
    (None, 'cannot read it (No such file or directory)'),
    ('/**: {ros__parameters: {k_v1: [0.5}', 'not YAML'),
    ('- 1\n- 2\n', 'not a ROS 2 params file'),
    ('/**: 3\n', ''),                             # (whatever the reader says of it)
    ('/**/configuration_controller: {ros__parameters: {xy_tolerance: fine}}',
     'parameter xy_tolerance must be a float'),
    ('/**/nav200_driver: {ros__parameters: {rate: 1000.0}}', 'parameter rate = 1000.0 is'),
    ('/**/plant_simulator: {ros__parameters: {start: {x: .nan}}}', 'must be finite'),
])
def test_a_missing_or_broken_params_file_is_refused(tmp_path, capsys, text, why) -> None:
    path = tmp_path / 'params.yaml'
    if text is not None:
        path.write_text(text)
    err = refusal(tmp_path, capsys, '--params-file', str(path), '--goal', '0', '0', '0')
    assert str(path) in err and why in err, err


def test_a_keystore_the_graph_cannot_start_under_is_refused(tmp_path, capsys,
                                                            monkeypatch) -> None:
    ns = '/sec'              # the last --namespace counts: refusal() gives one first
    root = tmp_path / 'ks'
    made = run_tool('-m', 'forklift_nav.tools.sros2_keystore', '--keystore', str(root),
                    '--namespace', ns)        # its goal sender is send_goal alone
    assert made.returncode == 0, made.stderr
    err = refusal(tmp_path, capsys, '--namespace', ns, '--keystore', str(root))
    assert f'{ns}/bringup: no identity_ca.cert.pem, cert.pem' in err, err
    assert err.rstrip().endswith(f'see sros2_keystore --keystore {root} --verify'), err
    assert f'{tmp_path / "x"} is not an SROS2 keystore (it has no enclaves/)' in refusal(
        tmp_path, capsys, '--keystore', str(tmp_path / 'x'))
    drill = ROOT / 'config' / 'drills' / 'pause.yaml'
    assert '--drill runs without DDS security' in refusal(
        tmp_path, capsys, '--namespace', ns, '--keystore', str(root), '--goal', '0', '0', '0',
        '--drill', str(drill))
    monkeypatch.setenv('ROS_SECURITY_ENABLE', 'true')
    monkeypatch.delenv('ROS_SECURITY_KEYSTORE', raising=False)
    assert 'without ROS_SECURITY_KEYSTORE' in refusal(tmp_path, capsys)
    # With bringup among the goal senders, the same keystore (from the environment) will do.
    again = run_tool('-m', 'forklift_nav.tools.sros2_keystore', '--keystore', str(root),
                     '--namespace', ns, '--goal-sender', 'send_goal', 'bringup')
    assert again.returncode == 0, again.stderr
    monkeypatch.setenv('ROS_SECURITY_KEYSTORE', str(root))
    args, _, _ = bringup.check_args(['--namespace', ns])
    assert args.keystore == root


def test_the_console_script_refuses_a_nan_goal_at_once(tmp_path) -> None:
    """`bringup --goal nan 0 0` used to start the whole graph and then hang."""
    ns = f'/nan_goal_{tmp_path.name}'
    done = run_tool('bringup', '--namespace', ns, '--goal', 'nan', '0', '0',
                    '--log-dir', str(tmp_path / 'logs'), timeout=30.0)
    assert done.returncode == 2 and done.stdout == ''
    assert done.stderr == 'bringup: error: --goal nan 0 0: X must be a finite number, not nan\n'
    assert running(f'__ns:={ns}') == '' and not (tmp_path / 'logs').exists()


# --- names of runs, the trace ----------------------------------------------------------------

def test_runs_in_the_same_second_get_their_own_directories_in_order(tmp_path) -> None:
    name = run_name()
    first, second, third = (new_run_dir(tmp_path, name) for _ in range(3))
    assert [first.name, second.name, third.name] == [name, f'{name}_2', f'{name}_3']
    later = run_name(datetime(2099, 1, 1))
    assert sorted([later, third.name, first.name, second.name]) == [
        first.name, second.name, third.name, later]
    (tmp_path / f'rosbag2_{name}').mkdir()
    assert free_path(tmp_path, f'rosbag2_{name}').name == f'rosbag2_{name}_2'


def test_the_run_trace_stays_bounded_and_spans_the_whole_run() -> None:
    """Ten hours at the pose rate (10 Hz) in a few thousand evenly spaced samples."""
    samples = 10 * 3600 * 10
    tracemalloc.start()
    runs = RunTrace()
    for k in range(samples):
        t = k * 0.1
        runs.add(t, (t, -t, 0.1), (t, -t, 0.1), (1.0, 0.2), (0.9, 0.19), 'forward')
    held, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    tr = runs.trace
    print(f'{samples} samples offered: {len(tr.t)} kept (every {runs.stride}th), '
          f'{held / 1e6:.2f} MB held')
    assert runs.capacity // 2 <= len(tr.t) <= runs.capacity
    assert held < 3e6
    lengths = {len(tr.t), len(tr.true_pose), len(tr.measured), len(tr.v_d), len(tr.delta_d),
               len(tr.v), len(tr.delta), len(tr.mode)}
    assert lengths == {len(tr.t)}
    steps = {round(b - a, 6) for a, b in zip(tr.t, tr.t[1:], strict=False)}
    assert steps == {round(runs.stride * 0.1, 6)}
    assert tr.t[0] == 0.0 and tr.t[-1] >= (samples - runs.stride) * 0.1 - 1e-6
    assert tr.true_pose[-1][0] == tr.t[-1]


def test_a_short_run_keeps_every_sample() -> None:
    runs = RunTrace(capacity=8)
    for k in range(8):
        runs.add(float(k), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 'idle')
    assert runs.trace.t == [float(k) for k in range(8)] and runs.stride == 1
    runs.add(8.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 'idle')
    assert runs.trace.t == [0.0, 2.0, 4.0, 6.0, 8.0] and runs.stride == 2
    with pytest.raises(ValueError, match='even'):
        RunTrace(capacity=7)


# --- the observer, on a manual clock ---------------------------------------------------------

JOINTS = DriveJoints.from_params(CONTROLLER.resolve())
BRINGUP_TOPICS = {'/t1/pose', '/t1/sim/true_pose', '/t1/drive_command', '/t1/drive_feedback',
                  '/t1/controller_status'}


class ObservedNode:
    """What an `Observer` uses of its rclpy node (subscriptions, a publisher, the ROS clock)."""

    def __init__(self, clock: ManualClock) -> None:
        self.clock = clock
        self.callbacks: dict[str, Callable[[Any], None]] = {}

    def create_subscription(self, _type: type, topic: str, callback: Callable[[Any], None],
                            _qos: object) -> None:
        assert topic not in self.callbacks, f'{topic} subscribed twice'
        self.callbacks[topic] = callback

    def create_publisher(self, _type: type, topic: str, _qos: object) -> SimpleNamespace:
        return SimpleNamespace(topic_name=topic)

    def get_clock(self) -> SimpleNamespace:
        return SimpleNamespace(now=lambda: SimpleNamespace(nanoseconds=round(self.clock() * 1e9)))

    def hear(self, topic: str, msg: object, after: float = 0.0) -> None:
        """`msg` arrives on `topic`, `after` s from now."""
        self.clock.advance(after)
        self.callbacks[topic](msg)


def status(level: int, mode: str, accepted: int = 0, message: str = '') -> DiagnosticStatus:
    return DiagnosticStatus(level=bytes([level]), name='configuration_controller',
                            message=message, values=[KeyValue(key='mode', value=mode),
                                                     KeyValue(key='goals_accepted',
                                                              value=str(accepted))])


def diagnostics(*entries: tuple[str, str, int, str]) -> DiagnosticArray:
    """/diagnostics of (name, hardware id, level, message) entries."""
    return DiagnosticArray(status=[DiagnosticStatus(name=n, hardware_id=h, level=bytes([lv]),
                                                    message=m) for n, h, lv, m in entries])


def odom(vx: float, stamp: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), round(stamp % 1 * 1e9)
    msg.pose.pose.position.x, msg.twist.twist.linear.x = 2.0, vx
    msg.pose.pose.orientation.w = 1.0
    return msg


def pose(x: float) -> PoseStamped:
    return pose_message(Pose2D(x, 0.0, 0.0), 'map', Time())


def test_bringup_and_a_drill_share_one_observer_timed_from_the_goal() -> None:
    """Each topic subscribed once; what came before the goal is kept at negative times."""
    node = ObservedNode(ManualClock(100.0))
    watch = Observer(node, '/t1', JOINTS)
    assert set(node.callbacks) == BRINGUP_TOPICS
    assert watch.goal_pub.topic_name == '/t1/goal_pose'
    drill = DrillRecorder({'/dev/pts/7', '/t1/configuration_controller'})
    watch.listen(drill)
    assert set(node.callbacks) == BRINGUP_TOPICS | {'/t1/sim/true_odom', '/diagnostics'}
    node.hear('/t1/pose', pose(1.0), after=2.0)
    node.hear('/t1/controller_status', status(OK, 'idle'))
    node.hear('/t1/sim/true_odom', odom(0.0, 7.0))
    node.hear('/diagnostics', diagnostics(
        ('nav200_driver: link', '/dev/pts/7', ERROR, 'no answer'),
        ('nav200_driver: link', '/dev/pts/9', ERROR, "another truck's"),
        ('plc_bridge: link', '/dev/pts/7', WARN, 'a warning'),
        ('plant_simulator: model', '/dev/pts/7', ERROR, 'not a source')))
    node.clock.advance(3.0)
    watch.start()
    assert watch.now() == 0.0 and not watch.trace.t
    record = drill.record
    assert record.poses == pytest.approx([-3.0])
    assert record.modes == [(pytest.approx(-3.0), 'idle')]
    assert record.alarms == [Alarm(pytest.approx(-3.0), 'nav200_driver', 'no answer')]
    assert [s.t for s in record.odom] == pytest.approx([-3.0]) and record.odom[0].stamp == 7.0
    assert watch.status_t == pytest.approx(-3.0) and drill.last_moving <= 0.0

    node.hear('/t1/sim/true_pose', pose(1.01), after=0.5)
    node.hear('/t1/controller_status', status(OK, 'forward', accepted=1))
    node.hear('/t1/drive_command', drive_command_message(JOINTS, 0.8, 0.1, Time()))
    node.hear('/t1/drive_feedback', drive_feedback_message(
        JOINTS, DriveState(0.7, 0.09, 0.0, 0.0), Time()))
    node.hear('/t1/pose', pose(1.0))
    node.hear('/t1/sim/true_odom', odom(0.7, 7.5))
    assert watch.trace.t == pytest.approx([0.5]) and watch.trace.mode == ['forward']
    assert watch.trace.true_pose[0][0] == 1.01 and watch.trace.measured[0][0] == 1.0
    assert watch.trace.v_d == pytest.approx([0.8]) and watch.trace.v == pytest.approx([0.7])
    assert watch.mode == 'forward' and watch.goals_accepted == 1
    assert watch.modes_seen == {'idle', 'forward'}
    assert watch.heard == {'pose', 'sim/true_pose', 'drive_feedback'}
    assert record.poses == pytest.approx([-3.0, 0.5]) and drill.last_moving == pytest.approx(0.5)
    node.hear('/t1/controller_status', status(ERROR, 'stopped', 1, 'pose frozen'), after=0.2)
    assert record.alarms[-1] == Alarm(pytest.approx(0.7), 'controller_status', 'pose frozen')
    assert watch.status_t == pytest.approx(0.7) == watch.now()
    assert watch.values() == {'mode': 'stopped', 'goals_accepted': '1'}


def test_the_observer_of_a_real_truck_subscribes_nothing_under_sim() -> None:
    node = ObservedNode(ManualClock())
    watch = Observer(node, '', JOINTS, simulated=False)
    watch.listen(DrillRecorder(set()))
    assert set(node.callbacks) == {'pose', 'drive_command', 'drive_feedback',
                                   'controller_status', '/diagnostics'}
    assert watch.mode == '' and watch.goals_accepted == 0 and watch.values() == {}


# --- the plot --------------------------------------------------------------------------------

def test_mode_segments_join_equal_neighbours() -> None:
    t = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    modes = ['', 'starting', 'backward', 'backward', 'settling', 'reached']
    assert mode_segments(t, modes) == [(0.1, 0.2, 'starting'), (0.2, 0.4, 'backward'),
                                       (0.4, 0.5, 'settling'), (0.5, 0.5, 'reached')]


def test_the_plot_has_heading_apart_mode_bands_a_title_and_plain_legends(tmp_path) -> None:
    result = run_scenario((2.0, 1.0, 0.3), (0.0, 0.0, 0.0), duration=40.0, record=True)
    title = 'bringup: start (2, 1, 0.3) to goal (0, 0, 0): reached after 12.3 s'
    fig = runs_figure([('robust', result.trace, result.final_pose)], result.goal, title=title)
    assert fig.get_suptitle() == title
    _, ax_pos, ax_theta, ax_v, ax_delta = fig.axes
    assert 'heading' in ax_theta.get_title() and ax_theta.get_ylabel() == '[rad]'
    assert len(ax_theta.get_lines()) == 1              # theta alone, not with x and y in metres
    assert len(ax_pos.get_lines()) == 2 and ax_pos.get_ylabel() == '[m]'
    assert ax_v.get_xlabel() == ax_delta.get_xlabel() == TIME_LABEL
    segments = mode_segments(result.trace.t, result.trace.mode)
    assert len(segments) >= 3
    for ax in (ax_pos, ax_theta, ax_v, ax_delta):
        assert len(ax.patches) == len(segments)    # one band per mode segment
        assert ax.get_xlim()[0] <= 0.0 <= result.trace.t[1]     # time from the goal
    legends = [ax.get_legend() for ax in fig.axes] + fig.legends
    texts = [t.get_text() for legend in legends for t in legend.get_texts()]
    assert texts.count('x') == 1 and 'theta' in texts and 'v_d (command)' in texts
    assert not [t for t in texts if t.endswith('(robust)')], texts    # no run-label suffixes
    (modes,) = fig.legends
    assert [t.get_text() for t in modes.get_texts()] == list(dict.fromkeys(
        m for _, _, m in segments))
    path = tmp_path / 'run.png'
    fig.savefig(path)
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_several_runs_are_told_apart_by_colour_once(tmp_path) -> None:
    runs = [run_scenario((2.0, 1.0, 0.3), (0.0, 0.0, 0.0), duration=20.0, record=True, law=law)
            for law in ('robust', 'nominal')]
    fig = runs_figure([(label, r.trace, r.final_pose) for label, r in zip(
        ('robust', 'nominal'), runs, strict=True)], runs[0].goal)
    texts = [t.get_text() for ax in fig.axes for t in ax.get_legend().get_texts()]
    assert texts.count('robust') == 1 and texts.count('nominal') == 1
    assert not fig.legends and not fig.axes[1].patches      # no bands for several runs
    plot_runs(runs, tmp_path / 'laws.png')                  # as reproduce_paper draws them
    assert (tmp_path / 'laws.png').read_bytes()[:4] == b'\x89PNG'


# --- set-up ----------------------------------------------------------------------------------

def test_setup_venv_shows_pip_progress_and_skips_a_second_time(tmp_path) -> None:
    """The script on a copy of the tree whose .venv python is a stand-in that logs its calls."""
    (tmp_path / 'scripts').mkdir()
    shutil.copy(ROOT / 'scripts' / 'setup_venv.sh', tmp_path / 'scripts')
    for name in ('requirements.txt', 'requirements-noble.txt', 'setup.py'):
        shutil.copy(ROOT / name, tmp_path)
    for venv in ('.venv', '.venv/noble'):        # the keystore test's Noble environment too
        python = tmp_path / venv / 'bin' / 'python'
        python.parent.mkdir(parents=True)
        python.write_text('#!/bin/sh\necho "$*" >> "$CALLS"\necho "Collecting $*"\n')
        python.chmod(python.stat().st_mode | stat.S_IEXEC)
    env = {**os.environ, 'CALLS': str(tmp_path / 'calls')}
    first = subprocess.run(['bash', str(tmp_path / 'scripts' / 'setup_venv.sh')], env=env,
                           capture_output=True, text=True, timeout=30)
    assert first.returncode == 0, first.stderr
    calls = (tmp_path / 'calls').read_text().splitlines()
    assert '-m pip install -r requirements.txt' in calls
    assert {'-m venv .venv/noble', '-m pip install -r requirements-noble.txt'} <= set(calls)
    assert not [c for c in calls if '--quiet' in c or ' -q' in c], calls
    assert 'Collecting -m pip install -r requirements.txt' in first.stdout   # pip's lines show
    assert 'setup_venv:' in first.stdout.splitlines()[0]      # what it does, before it does it
    again = subprocess.run(['bash', str(tmp_path / 'scripts' / 'setup_venv.sh')], env=env,
                           capture_output=True, text=True, timeout=30)
    assert again.returncode == 0 and again.stdout == ''
    assert (tmp_path / 'calls').read_text().splitlines() == calls


# --- the graph -------------------------------------------------------------------------------

def goal_poses(bag: Path) -> list[tuple[float, float]]:
    """(x, y) of every goal_pose message in a bag."""
    reader = open_bag(bag)
    try:
        (conn,) = [c for c in reader.connections if c.topic.endswith('/goal_pose')]
        assert find_topic(reader, conn.topic, 'geometry_msgs/msg/PoseStamped') is conn
        return [(m.pose.position.x, m.pose.position.y) for m in (
            TYPESTORE.deserialize_cdr(data, conn.msgtype)
            for _, _, data in read_messages(reader, [conn]))]
    finally:
        reader.close()


@pytest.mark.dds
def test_the_main_job_twice_keeps_each_run_with_its_goal_in_its_bag(
        processes: Processes, tmp_path: Path) -> None:
    from ros_harness import namespace
    ns = namespace('main_job')
    bags, logs = tmp_path / 'bags', tmp_path / 'logs'
    outputs = []
    for run in (1, 2):
        job = processes.start('bringup', '--namespace', ns, '--start', '2', '0', '0',
                              '--goal', '0', '0', '0', '--record', str(bags),
                              '--log-dir', str(logs), '--plot', str(tmp_path / f'run{run}.png'))
        assert job.wait(timeout=120.0) == 0, job.output()
        outputs.append(job.output())
        assert running(f'__ns:={ns}') == ''
    runs = sorted(bags.iterdir())
    assert len(runs) == 2 and all(b.name.startswith('rosbag2_') for b in runs)
    assert all(f'bringup: recording to {b}\n' in out
               for b, out in zip(runs, outputs, strict=True))
    for bag in runs:
        assert goal_poses(bag) == [(0.0, 0.0)]
        result = replay(bag)
        (goal,) = result.goals
        compared = result.compare()
        print(f'{bag.name}: replay reached at {goal.reached_at} s (recorded '
              f'{goal.recorded_reached_at} s); v_d max {compared.v_max:.3f} m/s, '
              f'RMS {compared.v_rms:.3f} m/s')
        assert goal.accepted and goal.reached_at is not None
        assert goal.recorded_reached_at is not None and compared.v_rms < 0.5
    run_logs = sorted(logs.iterdir())
    assert [d.name for d in run_logs] == [b.name.removeprefix('rosbag2_') for b in runs]
    for directory in run_logs:
        assert {p.name for p in directory.glob('*.log')} == {
            'plant_simulator.log', 'nav200_driver.log', 'plc_bridge.log',
            'configuration_controller.log', 'forklift_visualizer.log', 'bag_record.log'}
        assert 'goal (0.000, 0.000, 0.000) accepted' in (
            directory / 'configuration_controller.log').read_text()
    for out, run in zip(outputs, (1, 2), strict=True):
        seconds = [float(s) for s in re.findall(r'^bringup: +(\d+\.\d) s  ', out, re.M)]
        (reached,) = re.findall(r'^bringup: reached after (\d+\.\d) s', out, re.M)
        assert seconds[:3] == pytest.approx([1.0, 2.0, 3.0], abs=0.3), out  # each second
        assert seconds[-1] <= float(reached) < seconds[-1] + 1.5, out
        assert re.search(r'^bringup: +1\.\d s  \S.* +\d+\.\d\d m to go  [+-]\d\.\d\d m/s$',
                         out, re.M), out
        assert (tmp_path / f'run{run}.png').read_bytes()[:4] == b'\x89PNG'


@pytest.mark.dds
def test_a_node_that_does_not_come_up_is_named_with_its_log(
        processes: Processes, tmp_path: Path) -> None:
    """Real ports that are not there: the driver and the bridge never speak."""
    from ros_harness import namespace
    ns = namespace('stall')
    params = tmp_path / 'truck.yaml'
    params.write_text(f'/**/nav200_driver: {{ros__parameters: {{port: {tmp_path}/nav200}}}}\n'
                      f'/**/plc_bridge: {{ros__parameters: {{port: {tmp_path}/plc}}}}\n')
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    job = processes.start('bringup', '--real', '--namespace', ns, '--params-file', str(params),
                          '--goal', '0', '0', '0', '--startup-timeout', '4',
                          '--log-dir', str(tmp_path / 'logs'), env=env)
    assert job.wait(timeout=60.0) == 1
    out = job.output()
    assert running(f'__ns:={ns}') == ''
    # On a loaded machine the controller's goal_pose subscription may be discovered late too:
    # it is then named after the two that cannot come up.
    assert 'the graph did not come up within 4 s: nav200_driver, plc_bridge' in out, out
    assert re.search(r'^bringup: nav200_driver: no pose yet \(still running\); the end of '
                     r'\S+/nav200_driver.log:$', out, re.M), out
    assert f'cannot open {tmp_path}/nav200' in out           # its log's last lines
    assert f'cannot open {tmp_path}/plc' in out
    assert 'goal (' not in out                                  # no goal was sent
