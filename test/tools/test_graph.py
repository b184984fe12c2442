"""The whole node graph through real DDS and serial ptys: simulator, driver, bridge, controller.

Every graph runs under a namespace of this test process; `bringup.Graph` starts and stops it as
the `bringup` command does. The truth comes from `sim/true_pose`.
"""
from __future__ import annotations

from collections.abc import Iterator
import math
from pathlib import Path
import signal
import time

from geometry_msgs.msg import PoseStamped
from process_harness import Processes, ros_args, running
import pytest
from rclpy.duration import Duration
from rclpy.qos import qos_profile_sensor_data
from ros_harness import namespace, RosTestNode
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from forklift_nav.core.drive_joints import DriveJoints
from forklift_nav.core.geometry import wrap_angle
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.ros.messages import drive_command_message, planar_pose
from forklift_nav.sim.parameters import PLANT_SIMULATOR
from forklift_nav.tools.bringup import build_parser, Graph, Observer
from forklift_nav.tools.send_goal import goal_message

pytestmark = pytest.mark.dds
PARAMS = CONTROLLER.resolve()
TRUTH_RATE = PLANT_SIMULATOR['true_pose_rate'].default      # [Hz] sim/true_pose (no drill)


class Truck:
    """One simulated truck's graph, the goals sent to it and a test node watching it."""

    def __init__(self, tester: RosTestNode, tag: str, start: tuple[float, float, float],
                 log_dir: Path) -> None:
        self.ns = namespace(tag)
        args = build_parser().parse_args(['--namespace', self.ns, '--start', *map(str, start),
                                          '--log-dir', str(log_dir / tag)])
        self.graph = Graph(args)
        self.goals = Processes(log_dir / tag)
        self.tester = tester
        self.watch = Observer(tester.node, self.ns, DriveJoints.from_params(PARAMS))
        # Counted, so that a check that the truck stands waits for truth samples, not a time.
        self.truths = tester.listen(PoseStamped, f'{self.ns}/sim/true_pose',
                                    qos_profile_sensor_data)
        self.cable = tester.node.create_client(SetBool,
                                               f'{self.ns}/plant_simulator/nav200_connected')
        # A pose received means the driver's publisher is discovered, not only the simulator's.
        tester.spin_until(lambda: self.watch.true_pose and self.watch.status
                          and self.watch.pose is not None, f'{tag} to come up', timeout=30.0)

    def send_goal(self, *args: str, wait: bool = True, timeout: float = 90.0) -> int:
        """Run `send_goal` while spinning the test node; its exit code."""
        waits = ['--wait', '--timeout', str(timeout)] if wait else []
        goal = self.goals.start('send_goal', *args, *waits, *ros_args(self.ns))
        return self.tester.spin_until_exit(goal, timeout + 15.0)

    def error_to(self, goal: tuple[float, float, float]) -> tuple[float, float]:
        x, y, theta = self.watch.true_pose
        return math.hypot(x - goal[0], y - goal[1]), abs(wrap_angle(goal[2] - theta))

    def speed(self) -> float:
        return abs(self.watch.feedback[0])

    def next_truths(self, seconds: float, what: str) -> list[tuple[float, float, float]]:
        """The true poses of the next `seconds` of truth samples (waiting for them)."""
        return [planar_pose(m) for m in self.truths.next(round(seconds * TRUTH_RATE), what)]

    def set_nav200_cable(self, plugged: bool) -> None:
        self.tester.spin_until(self.cable.service_is_ready, 'the cable service')
        self.tester.result(self.cable.call_async(SetBool.Request(data=plugged)),
                           'the cable service reply')

    def stop(self) -> None:
        self.goals.stop_all()
        self.graph.stop()


@pytest.fixture(scope='module')
def tester() -> Iterator[RosTestNode]:
    node = RosTestNode('graph_test')
    yield node
    node.close()


@pytest.fixture(scope='module')
def truck(tester, tmp_path_factory) -> Iterator[Truck]:
    t = Truck(tester, 'truck', (3.0, 3.0, 0.0), tmp_path_factory.mktemp('graph'))
    yield t
    t.stop()


def test_backward_then_forward_goals_are_reached(truck: Truck) -> None:
    modes = truck.watch.modes_seen
    modes.clear()
    assert truck.send_goal('0', '0', '0') == 0
    assert 'backward' in modes and 'forward' not in modes
    truck.next_truths(0.3, 'true poses after the goal')       # the truth after the report
    xy, yaw = truck.error_to((0.0, 0.0, 0.0))
    assert xy <= PARAMS['xy_tolerance'] and yaw <= PARAMS['yaw_tolerance']
    modes.clear()
    assert truck.send_goal('2.5', '-0.4', '-10', '--degrees') == 0
    assert 'forward' in modes and 'backward' not in modes
    truck.next_truths(0.3, 'true poses after the goal')
    xy, yaw = truck.error_to((2.5, -0.4, math.radians(-10)))
    assert xy <= PARAMS['xy_tolerance'] and yaw <= PARAMS['yaw_tolerance']


def test_a_refused_goal_leaves_the_truck_as_it_was(truck: Truck) -> None:
    before = truck.watch.true_pose
    assert truck.send_goal('1', '1', '0', '--frame', 'odom', timeout=10.0) == 1
    # A second of truth samples after the refusal: a taken goal would have moved the truck.
    for pose in truck.next_truths(1.0, 'true poses after the refusal'):
        assert pose == pytest.approx(before, abs=2e-3)                 # friction dither only
    assert truck.speed() < 1e-3


def test_a_pulled_nav200_cable_stops_the_truck_and_it_resumes(truck: Truck) -> None:
    assert truck.send_goal('-2', '2.5', '0', wait=False) == 0
    truck.tester.spin_until(lambda: truck.speed() > 0.3, 'the truck to drive', timeout=20.0)
    truck.set_nav200_cable(False)
    truck.tester.spin_until(lambda: truck.watch.status.level == b'\x02', 'the fault')
    assert 'stale pose' in truck.watch.status.message
    truck.tester.spin_until(lambda: truck.speed() < 0.01, 'the truck to stop', timeout=5.0)
    stopped = truck.watch.true_pose
    for pose in truck.next_truths(1.0, 'true poses of the stopped truck'):
        assert math.dist(pose[:2], stopped[:2]) < 0.01
    truck.set_nav200_cable(True)
    truck.tester.spin_until(lambda: truck.watch.status.level == b'\x00', 'poses again',
                            timeout=20.0)
    truck.tester.spin_until(lambda: truck.speed() > 0.05, 'the truck to drive on',
                            timeout=20.0)
    assert truck.send_goal('-2', '2.5', '0') == 0          # and on to the goal


def test_a_foreign_drive_command_publisher_does_not_move_the_idle_truck(truck: Truck) -> None:
    """A stray publisher at 20 Hz asking for 1 m/s: the bridge blocks it, the truck stands.

    One command at each truth sample (20 Hz), 60 of them, every one acknowledged by its
    readers (the bridge among them); the truth samples meanwhile and just after are judged.
    """
    truck.tester.spin_until(lambda: truck.speed() < 1e-3, 'the truck to stand', timeout=20.0)
    before = truck.watch.true_pose
    intruder = RosTestNode('intruder')
    joints = DriveJoints.from_params(PARAMS)
    pub = intruder.node.create_publisher(JointState, f'{truck.ns}/drive_command', 10)
    commands = 60
    try:
        # A new participant may take a while to be matched on a loaded machine: from then on.
        truck.tester.spin_until(lambda: pub.get_subscription_count() >= 1,
                                'the intruder matched by the bridge')
        first = len(truck.truths.messages)
        sent = 0

        def commanded() -> bool:
            nonlocal sent
            while sent < min(commands, len(truck.truths.messages) - first):
                pub.publish(drive_command_message(joints, 1.0, 0.0,
                                                  intruder.node.get_clock().now().to_msg()))
                sent += 1
            return sent == commands
        truck.tester.spin_until(commanded, f'{commands} truth samples, a command at each',
                                timeout=30.0)
        assert pub.wait_for_all_acked(Duration(seconds=10.0))
        truck.next_truths(0.3, 'true poses after the last foreign command')
        assert truck.watch.status.level == b'\x02'
        assert 'foreign commander' in truck.watch.status.message
    finally:
        intruder.close()
    moved = max(math.dist(planar_pose(m)[:2], before[:2])
                for m in truck.truths.messages[first:])
    print(f'foreign drive_command at 20 Hz for 3 s: the idle truck moved {moved * 1e3:.1f} mm')
    assert moved <= 0.05


def test_two_trucks_under_namespaces_do_not_cross(truck: Truck, tester, tmp_path) -> None:
    other = Truck(tester, 'other', (-1.0, -3.0, 1.0), tmp_path)
    try:
        node = tester.node
        # Discovery of the second graph's endpoints may trail its first messages.
        tester.spin_until(lambda: node.count_subscribers(f'{other.ns}/drive_command') >= 1,
                          "the other bridge's subscription")
        assert node.count_publishers(f'{truck.ns}/pose') == 1
        assert node.count_publishers(f'{other.ns}/pose') == 1
        mine = truck.watch.true_pose
        assert other.send_goal('-1', '-1', '1.5') == 0
        xy, yaw = other.error_to((-1.0, -1.0, 1.5))
        assert xy <= PARAMS['xy_tolerance'] and yaw <= PARAMS['yaw_tolerance']
        assert truck.watch.true_pose == pytest.approx(mine, abs=2e-3)   # still
    finally:
        other.stop()


def test_a_killed_controller_leaves_the_truck_stopped_by_the_bridge(truck: Truck) -> None:
    assert truck.send_goal('3', '-3', '0', wait=False) == 0
    truck.tester.spin_until(lambda: truck.speed() > 0.5, 'the truck to drive', timeout=20.0)
    (proc,) = [p for name, p in truck.graph.procs if name == 'configuration_controller']
    proc.send_signal(signal.SIGKILL)
    killed = time.monotonic()
    truck.tester.spin_until(lambda: truck.speed() < 0.01, 'the truck to stop', timeout=5.0)
    stopped_after = time.monotonic() - killed
    # The bridge's command timeout (0.3 s) plus braking from at most 1.5 m/s.
    assert stopped_after < 1.5, stopped_after


def test_ctrl_c_on_bringup_stops_the_graph_and_leaves_a_zero_command(
        tester: RosTestNode, processes: Processes, tmp_path: Path) -> None:
    ns = namespace('ctrlc')
    watch = Observer(tester.node, ns, DriveJoints.from_params(PARAMS))
    bringup = processes.start('bringup', '--namespace', ns, '--start', '1', '1', '0',
                              '--log-dir', str(tmp_path))
    tester.spin_until(lambda: watch.pose is not None and watch.goal_pub.
                      get_subscription_count(), 'poses from the bringup graph', timeout=40.0)
    watch.goal_pub.publish(goal_message(-2.0, 1.0, 0.0, 'map', tester.node))
    tester.spin_until(lambda: abs(watch.command[0]) > 0.2, 'the truck to drive')
    bringup.proc.send_signal(signal.SIGINT)
    assert tester.spin_until_exit(bringup, 40.0) == 130, bringup.output()
    left = running(f'__ns:={ns}')
    assert left == '', f'processes left behind: {left}'
    # The controller's last words: a zero, held until its readers acknowledged it.
    tester.spin_until(lambda: watch.command[0] == 0.0, "the controller's zero last words")
