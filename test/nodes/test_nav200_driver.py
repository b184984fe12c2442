"""The real nav200_driver process against the emulator over a pty, through rclpy and real DDS.

Every pose the test receives is checked against the emulator's log of what it sent: it must be
the truck pose of one *intact* reply (not corrupted, late, invalid or an error), within 1 mm and
0.0005 rad, stamped when it arrived, and (on the reliable subscription) each reply at most
once and in order, so no old pose is ever republished as new.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
import functools
import itertools
import math
import os
import re
import signal
import statistics
import time

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from process_harness import Process, Processes, ros_args, tool
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from ros_harness import RosTestNode
from sensor_msgs.msg import JointState
from waiting import wait_until

from forklift_nav import nav200
from forklift_nav.core.geometry import (
    is_planar_unit_quaternion,
    Pose2D,
    quaternion_to_yaw,
    wrap_angle,
)
from forklift_nav.core.health import ERROR, OK, WARN
from forklift_nav.nav200.emulator import Nav200Emulator, SentPosition
from forklift_nav.nav200.fix_checks import fix_variances
from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.nav200.session import drive_to_body_velocity, LOG_INTERVAL
from forklift_nav.params.params_file import node_params

pytestmark = pytest.mark.dds

POSITION_TOLERANCE = 0.001  # m
ANGLE_TOLERANCE = 0.0005  # rad
STAMP_TOLERANCE = 0.5  # s between the emulator sampling a pose and the driver's arrival stamp
TIMEOUT = 0.5  # the driver's reply timeout in these tests


def moving_pose(x0: float, y0: float, theta0: float, vx: float = 0.2, vy: float = 0.05,
                omega: float = 0.1) -> Callable[[], tuple[float, float, float]]:
    """A pose that changes between any two replies, so each reply is recognisable."""
    start = time.monotonic()

    def source() -> tuple[float, float, float]:
        t = time.monotonic() - start
        return x0 + vx * t, y0 + vy * t, wrap_angle(theta0 + omega * t)
    return source


# ---------------------------------------------------------------------------------------------
# Test-side ROS

class PoseLog:
    """Poses received on one topic with a sensor-data and a reliable subscription."""

    def __init__(self, ros: RosTestNode, topic: str) -> None:
        self.best_effort: list[PoseStamped] = []
        self.reliable: list[PoseStamped] = []
        ros.node.create_subscription(PoseStamped, topic, self.best_effort.append,
                                     qos_profile_sensor_data)
        ros.node.create_subscription(
            PoseStamped, topic, self.reliable.append,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))


@pytest.fixture(scope='module')
def ros() -> Iterator[RosTestNode]:
    node = RosTestNode('nav200_driver_test', diagnostics=True)
    yield node
    node.close()


# ---------------------------------------------------------------------------------------------
# The driver as a process

@dataclass
class Driver:
    """`nav200_driver` started through its console script, as on the truck."""

    process: Process
    namespace: str
    port: str

    @property
    def node_name(self) -> str:
        return f'{self.namespace}/nav200_driver'


def launch_driver(processes: Processes, namespace: str, port: str, **params: object) -> Driver:
    """The driver on `port` under `namespace`, with this module's reply timeout."""
    args = ros_args(namespace, {'port': port, 'timeout': TIMEOUT, **params})
    return Driver(processes.start('nav200_driver', *args), namespace, port)


@pytest.fixture
def start_driver(processes: Processes) -> Callable[..., Driver]:
    return functools.partial(launch_driver, processes)

@pytest.fixture
def start_emulator() -> Iterator[Callable[..., Nav200Emulator]]:
    started: list[Nav200Emulator] = []

    def factory(*args: object, **kwargs: object) -> Nav200Emulator:
        emulator = Nav200Emulator(*args, **kwargs).start()
        started.append(emulator)
        return emulator

    yield factory
    for emulator in started:
        emulator.stop()


# ---------------------------------------------------------------------------------------------
# Checking poses against what the emulator sent

def _matches(msg: PoseStamped, entry: SentPosition) -> bool:
    p, q = msg.pose.position, msg.pose.orientation
    truck = entry.truck
    return (abs(p.x - truck.x) <= POSITION_TOLERANCE and abs(p.y - truck.y) <= POSITION_TOLERANCE
            and abs(wrap_angle(quaternion_to_yaw(q.x, q.y, q.z, q.w) - truck.theta))
            <= ANGLE_TOLERANCE)


def pose_problems(log: PoseLog, emulator: Nav200Emulator, ordered: bool = True) -> list[str]:
    """What is wrong with the poses received so far (empty when all is well)."""
    sent = list(emulator.sent_positions)
    by_mm: dict[int, list[int]] = {}
    for index, entry in enumerate(sent):
        if not math.isnan(entry.truck.x):
            by_mm.setdefault(round(entry.truck.x * 1000.0), []).append(index)

    def find(msg: PoseStamped, after: int) -> int | None:
        key = round(msg.pose.position.x * 1000.0)
        hits = sorted(i for k in (key - 1, key, key + 1) for i in by_mm.get(k, ())
                      if i > after and _matches(msg, sent[i]))
        return hits[0] if hits else None

    problems = []
    for name, messages, in_order in (('reliable', list(log.reliable), ordered),
                                     ('best effort', list(log.best_effort), False)):
        last = -1
        for msg in messages:
            q = msg.pose.orientation
            if msg.header.frame_id != 'map' or not is_planar_unit_quaternion(q.x, q.y, q.z, q.w):
                problems.append(f'{name}: bad frame or orientation {msg}')
            index = find(msg, last if in_order else -1)
            if index is None:
                earlier = find(msg, -1)
                why = ('an old pose republished' if earlier is not None and earlier <= last
                       else 'matches no reply the emulator sent')
                problems.append(f'{name}: {why}: {msg.pose}')
                continue
            entry = sent[index]
            if not entry.intact:
                problems.append(f'{name}: published a {entry.fault or "invalid"} reply: {entry}')
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if abs(stamp - entry.sampled_wall) > STAMP_TOLERANCE:
                problems.append(f'{name}: stamp {stamp:.3f} is far from the sample time '
                                f'{entry.sampled_wall:.3f}')
            if in_order:
                last = index
    return problems


def assert_poses_correct(ros: RosTestNode, log: PoseLog, emulator: Nav200Emulator,
                         ordered: bool = True) -> None:
    # The emulator logs a reply just after writing it, so a pose can arrive a moment before
    # its log entry: wait for the log to catch up, then report whatever is still wrong.
    problems: list[str] = []

    def correct() -> bool:
        problems[:] = pose_problems(log, emulator, ordered)
        return not problems
    wait_until(correct, 'every pose to match an intact reply', 3.0, ros.spin_once,
               lambda: '\n' + '\n'.join(problems[:5]))


def received_after(log: PoseLog, emulator: Nav200Emulator, index: int) -> int:
    """How many of the last reliably received poses come from replies after `index`."""
    sent = list(emulator.sent_positions)[index + 1:][:100]
    return sum(1 for msg in log.reliable[-100:] if any(_matches(msg, e) for e in sent))


# ---------------------------------------------------------------------------------------------
# Main scenario: one driver process, one emulator, faults one after the other

class Rig:
    """The module's driver and emulator, and the poses the test node receives from it."""

    def __init__(self, ros: RosTestNode, emulator: Nav200Emulator, driver: Driver) -> None:
        self.ros, self.emulator, self.driver = ros, emulator, driver
        self.poses = PoseLog(ros, f'{driver.namespace}/pose')

    def counter(self, task: str, key: str) -> int:
        return self.ros.diagnostics.counter(self.driver.port, task, key)

    def wait_for_new_poses(self, count: int, timeout: float = 20.0) -> None:
        """Wait until `count` poses from replies after the last one sent so far arrived."""
        index = len(self.emulator.sent_positions) - 1
        self.ros.spin_until(lambda: received_after(self.poses, self.emulator, index) >= count,
                            f'{count} new poses', timeout)


@pytest.fixture(scope='module')
def rig(ros, tmp_path_factory) -> Iterator[Rig]:
    folder = tmp_path_factory.mktemp('nav200_main')
    processes = Processes(folder)
    emulator = Nav200Emulator(moving_pose(3.0, -1.0, 0.4), str(folder / 'nav200')).start()
    try:
        yield Rig(ros, emulator, launch_driver(processes, '/nav200_main', emulator.path))
    finally:
        processes.stop_all()
        emulator.stop()


def test_poses_arrive_at_10_hz_and_match_the_emulated_pose(rig: Rig) -> None:
    ros, poses = rig.ros, rig.poses
    ros.spin_until(lambda: len(poses.reliable) >= 30 and len(poses.best_effort) >= 30,
                   '30 poses on both a reliable and a sensor-data subscription', 30.0)
    assert_poses_correct(ros, poses, rig.emulator)
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in poses.reliable]
    intervals = [b - a for a, b in itertools.pairwise(stamps[-25:])]
    assert 0.08 <= statistics.median(intervals) <= 0.12, intervals
    diagnostics, port = ros.diagnostics, rig.driver.port
    ros.spin_until(lambda: diagnostics.value(port, 'serial link', 'state') == 'positioning',
                   'the link status "positioning"', 10.0)
    link = diagnostics.get(port, 'serial link')
    assert link.level == OK and link.values['connected'] == 'true'
    assert link.values['device_version'] == '1.3.2 NAV200 emulator'
    # Judged against the 8 Hz scan head; the emulator measures at every request, 10 Hz.
    assert diagnostics.value(port, 'pose rate', 'Target frequency (Hz)') == '8'
    assert diagnostics.level(port, 'pose rate') == OK
    quality = diagnostics.get(port, 'position quality').values
    assert (quality['last_quality'], quality['last_reflectors']) == ('95', '6')
    assert rig.emulator.requests['SA'] >= 1 and rig.emulator.requests['PA'] >= 1


# fault, inject() arguments, diagnostics key that must count it (None: must not need one)
FAULT_CASES = {
    'garbage': ({'count': 5}, ('serial link', 'discarded_bytes')),
    'split': ({'count': 5}, None),
    'bad_bcc': ({'count': 3}, ('serial link', 'bcc_errors')),
    'drop': ({'count': 2}, ('serial link', 'timeouts')),
    'slow': ({'count': 1, 'delay': 2.5 * TIMEOUT}, ('serial link', 'timeouts')),
    'error': ({'count': 2, 'code': (1, 7, 9)}, ('serial link', 'device_errors')),
    'no_fix': ({'count': 3, 'quality': -1}, ('position quality', 'invalid_fixes')),
    'low_quality': ({'count': 3, 'quality': 20}, ('position quality', 'low_quality_fixes')),
}


@pytest.mark.parametrize('case', list(FAULT_CASES))
def test_injected_fault_is_survived_counted_and_never_published(rig: Rig, case: str) -> None:
    options, counted = FAULT_CASES[case]
    kind = {'no_fix': 'quality', 'low_quality': 'quality'}.get(case, case)
    rig.wait_for_new_poses(3)  # running normally, with fresh diagnostics
    before = rig.counter(*counted) if counted else 0
    first = len(rig.emulator.sent_positions)
    rig.emulator.inject(kind, **options)
    rig.ros.spin_until(lambda: rig.emulator.pending_faults == 0, f'the {case} faults', 20.0)
    rig.wait_for_new_poses(5)
    if counted:
        expected = before + (1 if case == 'garbage' else options['count'])
        rig.ros.spin_until(lambda: rig.counter(*counted) >= expected,
                           f'{counted[1]} to reach {expected}', 10.0)
    faulted = [e for e in list(rig.emulator.sent_positions)[first:] if e.fault]
    assert len(faulted) == options['count']
    if case in ('garbage', 'split'):
        # Those replies are still good, so they are published. Garbage may (about once in
        # thousands) hold a fake frame that passes every check and swallows the reply.
        needed = len(faulted) - (1 if case == 'garbage' else 0)
        rig.ros.spin_until(lambda: sum(any(_matches(m, e) for m in rig.poses.reliable[-100:])
                                       for e in faulted) >= needed, f'the {case} replies', 5.0)
    if case == 'error':
        assert 'no reflectors in layer' in rig.ros.diagnostics.value(
            rig.driver.port, 'serial link', 'last_device_error')
    assert_poses_correct(rig.ros, rig.poses, rig.emulator)


def test_port_vanishes_and_publishing_resumes_without_restart(rig: Rig) -> None:
    ros, port = rig.ros, rig.driver.port
    rig.wait_for_new_poses(3)
    reconnects = rig.counter('serial link', 'reconnects')
    rig.emulator.unplug()
    ros.spin_until(lambda: ros.diagnostics.value(port, 'serial link', 'connected') == 'false',
                   'the link to report "disconnected"', 10.0)
    assert ros.diagnostics.level(port, 'serial link') == ERROR
    ros.spin_until(lambda: rig.counter('serial link', 'port_errors') >= 2,
                   'failed re-open attempts', 10.0)
    rig.emulator.replug()
    rig.wait_for_new_poses(10, timeout=30.0)
    ros.spin_until(lambda: rig.counter('serial link', 'reconnects') == reconnects + 1,
                   'the reconnect to be counted', 10.0)
    assert rig.driver.process.running
    assert_poses_correct(ros, rig.poses, rig.emulator)


def test_parameters_change_at_runtime(rig: Rig) -> None:
    ros = rig.ros
    client = AsyncParameterClient(ros.node, rig.driver.node_name)
    assert client.wait_for_services(timeout_sec=10.0)

    def set_parameters(*params: Parameter) -> list:
        return ros.result(client.set_parameters(list(params)), 'the parameter reply').results

    assert set_parameters(Parameter('min_quality', value=99))[0].successful
    low = rig.counter('position quality', 'low_quality_fixes')
    ros.spin_until(lambda: rig.counter('position quality', 'low_quality_fixes') >= low + 5,
                   'fixes below min_quality to be withheld', 10.0)
    count = len(rig.poses.reliable)
    assert set_parameters(Parameter('min_quality', value=50))[0].successful
    rig.wait_for_new_poses(3)
    assert len(rig.poses.reliable) > count
    refused = set_parameters(Parameter('port', value='/dev/null'),
                             Parameter('speed_telegram', value='XX'),
                             Parameter('rate', value=100.0))
    assert not any(result.successful for result in refused)
    assert 'read-only' in refused[0].reason and 'speed_telegram' in refused[1].reason
    assert_poses_correct(ros, rig.poses, rig.emulator)


def test_the_pose_also_comes_with_its_covariance(rig: Rig) -> None:
    ros = rig.ros
    with_covariance: list[PoseWithCovarianceStamped] = []
    subscription = ros.node.create_subscription(
        PoseWithCovarianceStamped, f'{rig.driver.namespace}/pose_with_covariance',
        with_covariance.append, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    try:
        ros.spin_until(lambda: len(with_covariance) >= 10, 'poses with covariance', 20.0)
        rig.wait_for_new_poses(3)
    finally:
        ros.node.destroy_subscription(subscription)
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in rig.poses.reliable}
    variance_xy, variance_yaw = fix_variances(95, NAV200_DRIVER['stddev_xy'].default,
                                              NAV200_DRIVER['stddev_yaw'].default,
                                              Pose2D(0.0, 0.0, 0.0))
    for msg in with_covariance:
        twin = by_stamp[(msg.header.stamp.sec, msg.header.stamp.nanosec)]  # same stamp
        assert msg.header.frame_id == twin.header.frame_id == 'map'
        assert msg.pose.pose == twin.pose
        c = msg.pose.covariance
        assert (c[0], c[7], c[35]) == pytest.approx((variance_xy, variance_xy, variance_yaw))
        assert c[14] == c[21] == c[28] == 1e6
        assert sum(abs(v) for i, v in enumerate(c) if i not in (0, 7, 14, 21, 28, 35)) == 0


def test_sigint_stops_the_driver_cleanly_without_log_flood(rig: Rig) -> None:
    assert rig.driver.process.stop(signal.SIGINT) == 0
    output = rig.driver.process.output()
    assert 'Traceback' not in output, output
    # Dozens of faults were injected; each kind is logged once per episode, and at most once
    # per LOG_INTERVAL however often episodes start.
    warned: dict[str, list[float]] = {}
    for match in re.finditer(r'^\[WARN\] \[([\d.]+)\] \[[^\]]+\]: (\w+): ', output, re.M):
        warned.setdefault(match[2], []).append(float(match[1]))
    assert len(warned.get('port', [])) == 1, output
    for kind, stamps in warned.items():
        assert all(b - a >= LOG_INTERVAL for a, b in itertools.pairwise(stamps)), (kind, output)
    # Each of these came several in one episode (FAULT_CASES): fewer lines than faults, kind
    # by kind (a total against twice the lines, as before, hung on how many timeouts and port
    # errors the other tests happened to add: 12 against 12 once in CI).
    for kind, counted in {'bcc': ('serial link', 'bcc_errors'),
                          'timeout': ('serial link', 'timeouts'),
                          'device_error': ('serial link', 'device_errors'),
                          'no_fix': ('position quality', 'invalid_fixes'),
                          'low_quality': ('position quality', 'low_quality_fixes')}.items():
        assert 0 < len(warned.get(kind, [])) < rig.counter(*counted), (kind, output)


# ---------------------------------------------------------------------------------------------
# Other set-ups, each with its own driver process

def test_port_missing_at_start_then_appearing(ros, tmp_path, start_driver,
                                              start_emulator) -> None:
    link = str(tmp_path / 'nav200_later')
    driver = start_driver('/nav200_late', link)
    ros.spin_until(lambda: ros.diagnostics.counter(link, 'serial link', 'port_errors') >= 2,
                   'the driver to report the missing port', 20.0)
    status = ros.diagnostics.get(link, 'serial link')
    assert status.level == ERROR and status.values['connected'] == 'false'
    assert 'No such file' in status.message
    emulator = start_emulator(moving_pose(-2.0, 7.0, -2.5), link)
    poses = PoseLog(ros, '/nav200_late/pose')
    ros.spin_until(lambda: len(poses.reliable) >= 10, 'poses once the port appeared', 30.0)
    assert driver.process.running
    assert_poses_correct(ros, poses, emulator)
    assert driver.process.stop(signal.SIGTERM) == 0  # a service manager stops it with SIGTERM
    assert 'Traceback' not in driver.process.output()


def driving(ros, tmp_path, start_driver, start_emulator, ns: str,
            start: tuple[float, float, float]) -> tuple[Nav200Emulator, PoseLog, Driver]:
    """An emulated NAV200 moving from `start`, and a driver in `ns` publishing its poses."""
    emulator = start_emulator(moving_pose(*start), str(tmp_path / 'nav200'))
    poses = PoseLog(ros, f'{ns}/pose')
    driver = start_driver(ns, emulator.path)
    ros.spin_until(lambda: len(poses.reliable) >= 5, f'poses from {ns}', 30.0)
    return emulator, poses, driver


def test_a_second_driver_cannot_take_the_port(ros, tmp_path, start_driver,
                                              start_emulator) -> None:
    emulator, poses, owner = driving(ros, tmp_path, start_driver, start_emulator,
                                     '/nav200_owner', (2.0, 1.0, 0.0))
    # (Its statuses would have the owner's hardware_id: only its log is read.)
    thief = start_driver('/nav200_thief', emulator.path)
    thief.process.wait_until(lambda: 'in use by another process' in thief.process.output(),
                             'the refusal', 20.0)
    count = len(poses.reliable)
    ros.spin_until(lambda: len(poses.reliable) >= count + 5, 'the owner keeps its line', 10.0)
    assert thief.process.stop(signal.SIGTERM) == 0
    output = thief.process.output()
    assert output.count('in use by another process') == 1 and 'Traceback' not in output
    assert owner.process.running
    assert_poses_correct(ros, poses, emulator)


def test_a_killed_driver_restarted_gets_fixes_without_a_cable_pull(ros, tmp_path, start_driver,
                                                                   start_emulator) -> None:
    emulator, poses, first = driving(ros, tmp_path, start_driver, start_emulator,
                                     '/nav200_restart', (1.0, 1.0, 0.0))
    assert first.process.stop(signal.SIGKILL) == -signal.SIGKILL
    count = len(poses.reliable)
    second = start_driver('/nav200_restart', emulator.path)
    ros.spin_until(lambda: len(poses.reliable) >= count + 10, 'poses after the restart', 30.0)
    assert emulator.is_present and second.process.running
    assert 'cannot open' not in second.process.output()
    assert_poses_correct(ros, poses, emulator)


def test_mount_offset_and_speed_input(ros, tmp_path, start_driver, start_emulator) -> None:
    mount = Pose2D(0.6, -0.25, 0.3)
    heading = 1.0
    emulator = start_emulator(moving_pose(5.0, 4.0, heading, vy=0.0, omega=0.0),
                              str(tmp_path / 'nav200'), mount=tuple(mount))
    driver = start_driver('/nav200_speed', emulator.path, mount_x=mount.x, mount_y=mount.y,
                          mount_yaw=mount.theta, use_speed_input=True, feedback_timeout=0.3)
    poses = PoseLog(ros, '/nav200_speed/pose')
    feedback = ros.node.create_publisher(JointState, '/nav200_speed/drive_feedback', 10)
    steering, wheel = 0.3, 4.0

    def publish_feedback() -> None:
        msg = JointState(name=['steering_joint', 'traction_joint'],
                         position=[steering, math.nan], velocity=[math.nan, wheel])
        msg.header.stamp = ros.node.get_clock().now().to_msg()
        feedback.publish(msg)

    timer = ros.node.create_timer(0.05, publish_feedback)
    try:
        # The published pose is O_b's, although the emulator reports the scanner head.
        ros.spin_until(lambda: len(poses.reliable) >= 10, 'poses', 30.0)
        assert_poses_correct(ros, poses, emulator)
        vx, vy, omega = drive_to_body_velocity(wheel * 0.15, steering, 1.3)
        assert (vx, vy) == pytest.approx((0.6 * math.cos(0.3), 0.0))
        assert omega == pytest.approx(-0.6 / 1.3 * math.sin(0.3))
        expected = nav200.scanner_velocity(vx, vy, omega, mount)

        ros.spin_until(lambda: emulator.requests['Pw'] >= 5, 'Pw requests', 20.0)
        speed = emulator.last_speed
        assert not speed.absolute
        assert (speed.vx, speed.vy) == pytest.approx(expected[:2], abs=0.001)
        assert speed.omega == pytest.approx(expected[2], abs=2e-4)
        ros.spin_until(lambda: ros.diagnostics.level(emulator.path, 'speed input') == OK,
                       'the speed input status OK', 10.0)

        # PV: the same velocity in the layer frame, through the scanner's heading.
        client = AsyncParameterClient(ros.node, driver.node_name)
        assert client.wait_for_services(timeout_sec=10.0)
        assert ros.result(client.set_parameters([Parameter('speed_telegram', value='PV')]),
                          'the parameter reply').results[0].successful

        ros.spin_until(lambda: emulator.requests['PV'] >= 3, 'PV requests', 20.0)
        speed = emulator.last_speed
        world = nav200.rotate(expected[0], expected[1], heading + mount.theta)
        assert speed.absolute
        assert (speed.vx, speed.vy) == pytest.approx(world, abs=0.002)
        assert speed.omega == pytest.approx(expected[2], abs=2e-4)
    finally:
        ros.node.destroy_timer(timer)

    # Feedback stops: after feedback_timeout the driver falls back to PP.
    plain = emulator.requests['PP']
    ros.spin_until(lambda: emulator.requests['PP'] >= plain + 5, 'PP after feedback', 20.0)
    ros.spin_until(lambda: ros.diagnostics.level(emulator.path, 'speed input') == WARN,
                   'the speed input status WARN', 10.0)
    assert_poses_correct(ros, poses, emulator)
    ros.node.destroy_publisher(feedback)


def test_bad_parameters_stop_the_driver_with_a_clear_error(tmp_path, start_driver) -> None:
    driver = start_driver('/nav200_bad', str(tmp_path / 'none'), rate=500.0)
    assert driver.process.wait(30.0) == 1
    output = driver.process.output()
    assert 'cannot start' in output and 'rate' in output and 'Traceback' not in output


def test_console_script_is_installed() -> None:
    assert os.access(tool('nav200_driver'), os.X_OK)


def test_declared_defaults_equal_the_params_file() -> None:
    shipped = node_params('nav200_driver')
    for name, value in shipped.items():
        if name in NAV200_DRIVER:
            assert NAV200_DRIVER[name].default == value, name
    assert {'port', 'rate', 'mount_x', 'truck.wheelbase'} <= shipped.keys()
