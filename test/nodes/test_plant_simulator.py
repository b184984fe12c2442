"""`plant_simulator` in direct mode: faster than real time through /clock and use_sim_time."""
from __future__ import annotations

import time

from process_harness import Processes, ros_args
import pytest
from ros_harness import namespace, RosTestNode

from forklift_nav.core.drive_joints import DriveJoints
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.params.params_file import default_params_file
from forklift_nav.tools.bringup import Observer

pytestmark = pytest.mark.dds


def test_direct_mode_drives_to_a_goal_faster_than_real_time(processes: Processes) -> None:
    ns = namespace('direct')
    params = default_params_file()
    sim = processes.start('plant_simulator', *ros_args(ns, {
        'mode': 'direct', 'time_scale': 4.0, 'start.x': -2.0, 'start.y': 0.5}, params))
    controller = processes.start('configuration_controller',
                                 *ros_args(ns, {'use_sim_time': True}, params))
    tester = RosTestNode('direct_test')
    try:
        watch = Observer(tester.node, ns,
                         DriveJoints.from_params(CONTROLLER.resolve()))
        tester.spin_until(lambda: watch.pose and watch.status, 'poses and the controller')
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
    finally:
        tester.close()
        assert controller.stop() == 0, controller.output()
        assert sim.stop() == 0, sim.output()
