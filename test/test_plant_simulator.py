"""`plant_simulator` in direct mode: faster than real time through /clock and use_sim_time."""
from __future__ import annotations

import time

import pytest
from ros_harness import namespace, NodeProcess, RosTestNode

from forklift_nav.params.params_file import default_params_file, node_params
from forklift_nav.tools.bringup import Observer

pytestmark = pytest.mark.dds


def test_direct_mode_drives_to_a_goal_faster_than_real_time(tmp_path):
    ns = namespace('direct')
    common = ['--ros-args', '-r', f'__ns:={ns}', '--params-file', str(default_params_file())]
    sim = NodeProcess('plant_simulator', [*common, '-p', 'mode:=direct', '-p', 'time_scale:=4.0',
                                          '-p', 'start.x:=-2.0', '-p', 'start.y:=0.5'], tmp_path)
    controller = NodeProcess('configuration_controller', [*common, '-p', 'use_sim_time:=true'],
                             tmp_path)
    tester = RosTestNode('direct_test')
    try:
        watch = Observer(tester.node, ns, node_params('configuration_controller')[
            'truck.wheel_radius'])
        tester.spin_until(lambda: watch.pose and watch.status, 'poses and the controller')
        stamp = watch.pose.header.stamp
        first = stamp.sec + stamp.nanosec * 1e-9
        wall0 = time.monotonic()
        goal = NodeProcess('send_goal', ['0', '0', '0', '--wait', '--timeout', '60',
                                         '--ros-args', '-r', f'__ns:={ns}'], tmp_path)
        tester.spin_until(lambda: goal.proc.poll() is not None, 'the goal', timeout=90.0)
        assert goal.stop() == 0, goal.output()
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
