"""`plant_simulator`: direct mode, the truth on sim/true_odom, the drill parameters, re-opens.

Direct mode runs faster than real time through /clock and use_sim_time; sim/true_odom carries
the model's own speeds and time; `drill.*` freeze or offset the NAV200 emulator (hardware).
"""
from __future__ import annotations

import math
from pathlib import Path
import signal
import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from process_harness import Processes, ros_args
import pytest
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from ros_harness import namespace, RosTestNode
import serial
from waiting import wait_until

from forklift_nav import nav200
from forklift_nav.core.drive_joints import DriveJoints
from forklift_nav.core.geometry import quaternion_to_yaw
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.nav200 import StreamParser, Telegram
from forklift_nav.params.params_file import default_params_file
from forklift_nav.tools.bringup import Observer

pytestmark = pytest.mark.dds


def set_parameters(tester: RosTestNode, ns: str, values: dict[str, object],
                   atomically: bool = False) -> list:
    """Set plant_simulator parameters over its service; the results."""
    srv = SetParametersAtomically if atomically else SetParameters
    name = 'set_parameters_atomically' if atomically else 'set_parameters'
    client = tester.node.create_client(srv, f'{ns}/plant_simulator/{name}')
    tester.spin_until(client.service_is_ready, 'the parameter service')
    request = srv.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                      for k, v in values.items()])
    response = tester.result(client.call_async(request), 'the parameter reply')
    tester.node.destroy_client(client)
    return [response.result] if atomically else list(response.results)


def test_direct_mode_drives_to_a_goal_faster_than_real_time(processes: Processes) -> None:
    ns = namespace('direct')
    params = default_params_file()
    sim = processes.start('plant_simulator', *ros_args(ns, {
        'mode': 'direct', 'time_scale': 4.0, 'start.x': -2.0, 'start.y': 0.5,
        'true_pose_rate': 50.0}, params))
    controller = processes.start('configuration_controller',
                                 *ros_args(ns, {'use_sim_time': True}, params))
    tester = RosTestNode('direct_test')
    try:
        watch = Observer(tester.node, ns,
                         DriveJoints.from_params(CONTROLLER.resolve()))
        odom: list[Odometry] = []
        tester.node.create_subscription(Odometry, f'{ns}/sim/true_odom', odom.append, 100)
        tester.spin_until(lambda: watch.pose and watch.status and odom,
                          'poses, the controller and the truth')
        (refused,) = set_parameters(tester, ns, {'drill.pose_freeze': True})
        assert not refused.successful and 'hardware mode only' in refused.reason
        stamp = watch.pose.header.stamp
        first = stamp.sec + stamp.nanosec * 1e-9
        wall0 = time.monotonic()
        goal = processes.start('send_goal', '0', '0', '0', '--wait', '--timeout', '60',
                               *ros_args(ns))
        assert tester.spin_until_exit(goal, 90.0) == 0, goal.output()

        wall = time.monotonic() - wall0
        stamp = watch.pose.header.stamp
        simulated = stamp.sec + stamp.nanosec * 1e-9 - first
        assert simulated > 2.0 * wall           # 4x asked; a loaded machine may give less
        x, y, _ = watch.true_pose
        assert abs(x) < 0.02 and abs(y) < 0.02
        check_true_odom(odom, first)
    finally:
        tester.close()
        assert controller.stop() == 0, controller.output()
        assert sim.stop() == 0, sim.output()


# The yaw rate (16)-(18), v sin(delta) / l, changes at most (a_max + v_max delta_rate_max) / l;
# the mean of its two ends is then off its average over a gap dt by at most a quarter of that
# times dt (a loaded machine spreads the samples of the 4x simulated time).
LIMITS = CONTROLLER.resolve()
YAW_ACCEL_MAX = (LIMITS['limits.a_max'] + LIMITS['limits.v_max'] * LIMITS['limits.delta_rate_max']
                 ) / LIMITS['truck.wheelbase']


def check_true_odom(odom: list[Odometry], sim_start: float) -> None:
    """sim/true_odom: frames, the body's time in the stamps, speeds that fit the path."""
    assert {(m.header.frame_id, m.child_frame_id) for m in odom} == {('map', 'base_link')}
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in odom]
    assert stamps == sorted(stamps) and stamps[-1] - sim_start > 2.0     # simulated time
    moving = 0
    for a, b, ta, tb in zip(odom, odom[1:], stamps, stamps[1:], strict=False):
        if tb - ta < 0.01:
            continue
        pa, pb = a.pose.pose.position, b.pose.pose.position
        path_speed = math.hypot(pb.x - pa.x, pb.y - pa.y) / (tb - ta)
        v = 0.5 * (math.hypot(a.twist.twist.linear.x, a.twist.twist.linear.y)
                   + math.hypot(b.twist.twist.linear.x, b.twist.twist.linear.y))
        # The twist is the model's: between samples it fits the path within what a speed
        # changing at |dv/dt| <= 1 m/s^2 (the limits) can differ from its endpoints' mean.
        assert path_speed == pytest.approx(v, abs=0.03 + 0.05 * v + 1.0 * (tb - ta))
        qa, qb = a.pose.pose.orientation, b.pose.pose.orientation
        turn = (quaternion_to_yaw(qb.x, qb.y, qb.z, qb.w)
                - quaternion_to_yaw(qa.x, qa.y, qa.z, qa.w)) / (tb - ta)
        wz = 0.5 * (a.twist.twist.angular.z + b.twist.twist.angular.z)
        if abs(turn) < 3.0:                               # not across the +-pi wrap
            assert turn == pytest.approx(wz, abs=0.05 + 0.25 * YAW_ACCEL_MAX * (tb - ta))
        moving += v > 0.3
    assert moving > 10


class Nav200Client:
    """The driver's side of the emulated NAV200: 19200 8E1, one request at a time."""

    def __init__(self, path: str) -> None:
        self.port = serial.Serial(path, 19200, parity=serial.PARITY_EVEN, timeout=0.05)
        self.parser = StreamParser()

    def ask(self, request: Telegram) -> Telegram:
        self.port.write(request.encode())
        items: list = []
        wait_until(lambda: items, 'the reply', 2.0,
                   lambda: items.extend(self.parser.feed(self.port.read(64))))
        assert len(items) == 1 and isinstance(items[0], Telegram), items
        return items[0]


def test_drill_parameters_freeze_and_offset_the_nav200(processes: Processes,
                                                       tmp_path: Path) -> None:
    ns = namespace('drillparams')
    link = tmp_path / 'nav200'
    sim = processes.start('plant_simulator', *ros_args(ns, {
        'start.x': 2.0, 'start.y': -1.0, 'start.theta': 0.5, 'nav200_link': str(link),
        'plc_link': str(tmp_path / 'plc')}, default_params_file()))
    sim.wait_until(link.exists, 'the NAV200 link', 20.0)
    tester = RosTestNode('drill_params_test')
    client = Nav200Client(str(link))
    try:
        assert client.ask(nav200.standby()) == nav200.standby()
        assert client.ask(nav200.positioning()) == nav200.positioning()
        live = [client.ask(nav200.get_position()).encode() for _ in range(3)]
        assert len(set(live)) == 3                      # the noise of Section 5.1
        assert all(r.successful for r in set_parameters(tester, ns, {'drill.pose_freeze': True}))
        frozen = [client.ask(nav200.get_position()).encode() for _ in range(3)]
        assert len(set(frozen)) == 1                    # the last fix, bit for bit
        set_parameters(tester, ns, {'drill.pose_freeze': False})
        (done,) = set_parameters(tester, ns, {'drill.pose_offset_x': 1.0,
                                              'drill.pose_offset_y': -0.5,
                                              'drill.pose_offset_theta': 0.2}, atomically=True)
        assert done.successful, done.reason
        fix = nav200.decode_position(client.ask(nav200.get_position()))
        assert (fix.x, fix.y, fix.theta) == pytest.approx((3.0, -1.5, 0.7), abs=0.012)
        (refused,) = set_parameters(tester, ns, {'noise': False})
        assert not refused.successful                   # the rest stays read-only
        (refused,) = set_parameters(tester, ns, {'drill.pose_offset_x': 1e3})
        assert not refused.successful
    finally:
        client.port.close()
        tester.close()
        assert sim.stop() == 0, sim.output()
    assert 'drill: NAV200 frozen' in sim.output()


def test_a_restarted_nav200_driver_reopens_the_simulators_pty(processes: Processes,
                                                              tmp_path: Path) -> None:
    # Re-opening the same pty with even parity failed with EINVAL (a pty drops PARENB), so
    # a killed driver got no fixes again until a simulated cable pull made a new pty.
    ns = namespace('nav200restart')
    link = tmp_path / 'nav200'
    sim = processes.start('plant_simulator', *ros_args(ns, {
        'nav200_link': str(link), 'plc_link': str(tmp_path / 'plc')}, default_params_file()))
    sim.wait_until(link.exists, 'the NAV200 link', 20.0)
    tester = RosTestNode('nav200_restart_test')
    poses: list[PoseStamped] = []
    tester.node.create_subscription(PoseStamped, f'{ns}/pose', poses.append, 10)
    try:
        for attempt in range(2):
            driver = processes.start('nav200_driver', *ros_args(ns, {'port': str(link)}))
            target = len(poses) + 5
            tester.spin_until(lambda target=target: len(poses) >= target,
                              f'poses from driver {attempt + 1}', 30.0)
            assert 'cannot open' not in driver.output(), driver.output()
            assert driver.stop(signal.SIGKILL) == -signal.SIGKILL
    finally:
        tester.close()
        assert sim.stop() == 0, sim.output()
    assert 'cable' not in sim.output()   # no cable was pulled
