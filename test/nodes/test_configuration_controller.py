"""The real `configuration_controller` process through rclpy and DDS.

A test node plays the truck on the x axis: the NAV200 driver (a pose every T), the PLC bridge
(feedback at 20 Hz on the poses' time line: the drive follows the last command and the wheel
rolls as far as the truck moves) and the user (goals, the services, parameter changes), and
checks what the controller publishes. The poses go out at the NAV200's scans, a timer of
period T: the controller's timeouts and its fault stops run on the steady clock, its rate
limits and `pose_check.recovery_time` on the poses' stamps, and only stamps that keep pace
with the steady clock exercise both as on the truck.
"""
from __future__ import annotations

from collections.abc import Iterator
import itertools
import math
import signal

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from process_harness import Processes, ros_args
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_system_default, QoSProfile
from ros_harness import namespace, RosTestNode, TIMEOUT
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from forklift_nav.core.drive_joints import DriveJoints, DriveState
from forklift_nav.core.geometry import Pose2D, yaw_to_quaternion
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.supervisor import Supervisor
from forklift_nav.params.params_file import default_params_file, node_params
from forklift_nav.ros.messages import drive_feedback_message
from forklift_nav.ros.publisher_check import DISCOVERY_GRACE

pytestmark = pytest.mark.dds
PARAMS = node_params('configuration_controller')
R = PARAMS['truck.wheel_radius']
T = PARAMS['period']
RECOVERY_POSES = round(PARAMS['pose_check.recovery_time'] / PARAMS['period']) + 1
JOINTS = DriveJoints.from_params(CONTROLLER.defaults())


class Rig(RosTestNode):
    """The controller process and a test node wired to its topics."""

    def __init__(self, processes: Processes, name: str = 'cc',
                 params: dict[str, object] | None = None, own_params: str = '') -> None:
        super().__init__('controller_test')
        self.stamp_ns = 1_000_000_000
        self.x = -3.0                       # where the truck is [m], heading +x
        self.start_x = self.x               # where its wheel angle would be 0
        self.sent: tuple[DriveState, int] | None = None    # the wheels at the last pose
        self.ns = namespace(name)
        extra = []
        if own_params:            # beats the shipped file's /** sections, as -p cannot
            path = processes.directory / f'{name}_params.yaml'
            path.write_text(f'{self.ns}/configuration_controller:\n  ros__parameters:\n'
                            f'    {own_params}\n')
            extra = ['--params-file', str(path)]
        self.process = processes.start('configuration_controller', *ros_args(
            self.ns, params, params_file=default_params_file()), *extra)
        node = self.node
        self.pose_pub = node.create_publisher(PoseStamped, f'{self.ns}/pose',
                                              qos_profile_system_default)
        self.goal_pub = node.create_publisher(PoseStamped, f'{self.ns}/goal_pose',
                                              QoSProfile(depth=10))
        self.commands: list[JointState] = []
        self.statuses: list[DiagnosticStatus] = []
        node.create_subscription(JointState, f'{self.ns}/drive_command', self.commands.append,
                                 10)
        node.create_subscription(DiagnosticStatus, f'{self.ns}/controller_status',
                                 self.statuses.append, 10)
        self.odom: list[Odometry] = []
        node.create_subscription(Odometry, f'{self.ns}/odom', self.odom.append, 10)
        self.feedback_pub = node.create_publisher(JointState, f'{self.ns}/drive_feedback', 10)
        self.feedback = True
        node.create_timer(0.05, self._publish_feedback)
        self._fix: Pose2D | None = None           # the pose of the NAV200's next scan
        self.posed = False                        # a pose was sent
        self._fix_sent: PoseStamped | None = None
        node.create_timer(T, self._on_scan)
        self.cancel = node.create_client(Trigger, f'{self.ns}/configuration_controller/cancel')
        self.accept = node.create_client(
            Trigger, f'{self.ns}/configuration_controller/accept_pose')
        self.params = AsyncParameterClient(node, f'{self.ns}/configuration_controller')
        self.spin_until(lambda: self.pose_pub.get_subscription_count()
                        and self.goal_pub.get_subscription_count()
                        and self.feedback_pub.get_subscription_count()
                        and self.node.count_publishers(f'{self.ns}/drive_command'),
                        'the controller to start')
        # The wheels heard before the first goal: the controller publishes odom once it has.
        self.spin_until(lambda: self.odom, 'the odometry of the first feedback')

    def _publish_feedback(self) -> None:
        """The wheels as they were at the last pose (`sent`), or as they are before any."""
        if self.feedback:
            wheels, stamp_ns = self.sent or (self.wheels(), self.stamp_ns)
            stamp = PoseStamped().header.stamp
            stamp.sec, stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            self.feedback_pub.publish(drive_feedback_message(JOINTS, wheels, stamp))

    def wheels(self) -> DriveState:
        """The drive following the last command, its wheel where the truck is."""
        v = v_delta(self.commands[-1])[0] if self.commands else 0.0
        return DriveState(v, 0.0, 0.0, (self.x - self.start_x) / R)

    def pose_msg(self, pose: Pose2D, frame: str = 'map') -> PoseStamped:
        msg = PoseStamped()
        self.stamp_ns += round(T * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.stamp_ns, 1_000_000_000)
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y = pose.x, pose.y
        q = yaw_to_quaternion(pose.theta)
        (msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z,
         msg.pose.orientation.w) = q
        return msg

    def send_goal(self, goal: Pose2D, frame: str = 'map', quaternion=None) -> DiagnosticStatus:
        msg = self.pose_msg(goal, frame)
        if quaternion is not None:
            (msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z,
             msg.pose.orientation.w) = quaternion
        self.statuses.clear()
        self.goal_pub.publish(msg)
        return self.spin_until(lambda: self.statuses and self.statuses[-1], 'a status')

    def send_pose(self, pose: Pose2D) -> PoseStamped:
        """Publish the wheels at the pose's stamp, then the pose; the pose sent."""
        msg = self.pose_msg(pose)
        self.sent = self.wheels(), self.stamp_ns
        self._publish_feedback()
        self.pose_pub.publish(msg)
        self.posed = True
        return msg

    def _on_scan(self) -> None:
        if self._fix is not None:
            self._fix_sent, self._fix = self.send_pose(self._fix), None

    def scan(self, pose: Pose2D) -> PoseStamped:
        """`send_pose` at the NAV200's next scan (this node spins until then); the pose sent."""
        self._fix, self._fix_sent = pose, None
        return self.spin_until(lambda: self._fix_sent, "the NAV200's next scan")

    def answer(self, pose: Pose2D) -> JointState:
        """`scan`; the command answering it, once the status after it came too.

        The controller publishes the command, then the status; both come while this node
        spins, on their own topics.
        """
        msg = self.scan(pose)
        self.commands.clear()
        statuses = len(self.statuses)
        answer = self.spin_until(lambda: next(
            (c for c in self.commands if c.header.stamp == msg.header.stamp), None),
            'the command answering a pose')
        self.spin_until(lambda: len(self.statuses) > statuses, 'the status after a pose')
        return answer

    def drive(self, samples: int, offset: float = 0.0) -> list[JointState]:
        """`samples` poses every T, the truck moving as commanded; the answers.

        The NAV200 reports the truck `offset` metres ahead of where it is.
        """
        answers = []
        for _ in range(samples):
            answers.append(self.answer(Pose2D(self.x + offset, 0.0, 0.0)))
            self.x += v_delta(answers[-1])[0] * T
        return answers

    def start_driving(self) -> JointState:
        """A goal 3 m ahead of the truck put at (-3, 0); the 6th command once poses are trusted.

        The truck is carried there (its wheel does not turn) and `~/accept_pose` re-localises
        it. The poses pause until the controller reports them stale (`pose_timeout`), so that
        the fixes always have to agree for `pose_check.recovery_time` again, however slow the
        machine. A controller that has heard no pose yet (this test run alone) first gets one
        where the truck stands: without a goal, only a pose heard can go stale.
        """
        if not self.posed:
            self.scan(Pose2D(self.x, 0.0, 0.0))
        self.start_x += -3.0 - self.x
        self.x = -3.0
        self.sent = self.wheels(), self.stamp_ns
        self.commands.clear()
        self.statuses.clear()
        self.spin_until(lambda: any('stale pose' in values(s)['faults'] for s in self.statuses),
                        'the stale-pose fault while the truck is carried')
        self.accept_pose()
        self.send_goal(Pose2D(0.0, 0.0, 0.0))
        return self.drive(RECOVERY_POSES + 5)[-1]

    def accept_pose(self) -> None:
        assert self.spin_until(lambda: self.accept.service_is_ready(), 'accept_pose')
        assert self.result(self.accept.call_async(Trigger.Request()), 'the reply').success

    def status_values(self) -> dict[str, str]:
        return values(self.statuses[-1])

    def goals_decided(self) -> int:
        """Goals accepted and refused, as the last status counts them (0 before any)."""
        last = values(self.statuses[-1]) if self.statuses else {}
        return int(last.get('goals_accepted', 0)) + int(last.get('goals_refused', 0))

    def close(self) -> None:
        code = self.process.stop()
        super().close()
        assert code == 0, self.process.output()


@pytest.fixture(scope='module')
def rig(tmp_path_factory) -> Iterator[Rig]:
    processes = Processes(tmp_path_factory.mktemp('controller'))
    try:
        r = Rig(processes)
        yield r
        r.close()
    finally:
        processes.stop_all()



def values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def v_delta(command: JointState) -> tuple[float, float]:
    assert command.name == ['steering_joint', 'traction_joint']
    assert math.isnan(command.position[1]) and math.isnan(command.velocity[0])
    return command.velocity[1] * R, command.position[0]


def test_one_command_per_pose_as_the_core_computes_it(rig: Rig) -> None:
    offline = Supervisor.from_params(PARAMS)
    offline.on_feedback(rig.wheels(), rig.stamp_ns, 0.0)     # the standing truck, as seen
    status = rig.send_goal(Pose2D(0.0, 0.0, 0.0))
    assert status.message == 'starting'
    offline.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))
    poses = [Pose2D(-3.0 + 0.02 * k, 0.1, 0.05) for k in range(15)]
    for k, pose in enumerate(poses):
        rig.x = pose.x
        answer = rig.answer(pose)
        offline.on_feedback(*rig.sent, T * k)
        expected = offline.on_pose('map', pose.x, pose.y, yaw_to_quaternion(pose.theta),
                                   T * k, rig.stamp_ns)
        assert v_delta(answer) == pytest.approx(tuple(expected), abs=1e-12), (
            rig.statuses[-1].message if rig.statuses else 'no status')
    assert v_delta(answer)[0] > 0.2
    values = rig.status_values()
    assert values['mode'] == 'forward' and float(values['rho']) == pytest.approx(   # the laws'
        math.hypot(poses[-1].x, 0.1), abs=0.002)        # pose: fixes and wheels blended


@pytest.mark.parametrize('frame, goal, quaternion, words', [
    ('odom', Pose2D(1.0, 0.0, 0.0), None, "frame 'odom' is not 'map'"),
    ('map', Pose2D(math.nan, 0.0, 0.0), None, 'not a finite number'),
    ('map', Pose2D(1.0, 0.0, 0.0), (0.0, 0.0, 0.5, 0.5), 'not a unit rotation about z'),
    ('map', Pose2D(1.0, 0.0, 0.0), (0.7071068, 0.0, 0.0, 0.7071068), 'not a unit rotation'),
    ('map', Pose2D(80.0, 0.0, 0.0), None, 'outside the workspace'),
])
def test_a_refused_goal_leaves_the_truck_as_it_was(rig: Rig, frame, goal, quaternion,
                                                   words) -> None:
    before = rig.start_driving()
    status = rig.send_goal(goal, frame, quaternion)
    assert status.level == DiagnosticStatus.WARN and words in status.message
    after = rig.drive(1)[0]
    assert rig.status_values()['goal_x'] == '0' and rig.status_values()['mode'] == 'forward'
    # Driving on as before: still speeding up (how fast by now depends on which pose the
    # fixes were trusted again at, on a loaded machine one later).
    assert v_delta(after)[0] >= v_delta(before)[0] > 0.0


def test_a_flood_of_goals_writes_about_one_log_line_a_second(rig: Rig) -> None:
    """1000 goals/s, half of them refused: a few lines, and the goals counted.

    The flood lasts until the log throttle (a line a second) has held lines back, of accepted
    goals and of refused ones. The depth-10 queues drop most of the burst; hundreds still
    arrive.
    """
    rig.send_goal(Pose2D(0.0, 0.0, 0.0))
    start = len(rig.process.output())
    goals = rig.status_values()
    decided = rig.goals_decided()
    stamp_ns = rig.stamp_ns
    k = itertools.count()

    def burst() -> None:
        for n in itertools.islice(k, 50):           # never the last word's goal (y = 0)
            msg = rig.pose_msg(Pose2D(0.0, 0.001 * (1 + n % 7), 0.0), 'map' if n % 2 else 'odom')
            rig.stamp_ns = stamp_ns                 # goals do not move the poses' time line
            rig.goal_pub.publish(msg)

    flood = rig.node.create_timer(0.05, burst)      # 50 goals every 0.05 s
    try:
        rig.spin_until(lambda: rig.process.output()[start:].count('more in the last 1 s') >= 2
                       and rig.goals_decided() >= decided + 200,
                       'lines held back by the throttle, of accepted and of refused goals')
    finally:
        rig.node.destroy_timer(flood)
    # The last word, accepted: its status comes after every goal of the flood (one queue).
    rig.goal_pub.publish(rig.pose_msg(Pose2D(0.0, 0.0, 0.0)))
    rig.spin_until(lambda: float(rig.status_values()['goal_y']) == 0.0, 'the last goal taken')
    lines = rig.process.output()[start:].count('goal ')
    assert lines <= 8, rig.process.output()[-2000:]
    now = rig.status_values()
    assert (int(now['goals_accepted']) - int(goals['goals_accepted'])
            + int(now['goals_refused']) - int(goals['goals_refused'])) >= 200
    assert 'more in the last 1 s' in rig.process.output()


def controlled_stop(start: float, commands: list[JointState]) -> bool:
    """The speeds fall at `limits.fault_deceleration` per period T, to zero."""
    step = PARAMS['limits.fault_deceleration'] * PARAMS['period']
    speeds = [start] + [v_delta(c)[0] for c in commands]
    return speeds[-1] == 0.0 and all(
        a - b == pytest.approx(min(step, a)) for a, b in itertools.pairwise(speeds) if a > 0.0)


def test_an_empty_frame_goal_and_the_cancel_service_stop_the_truck(rig: Rig) -> None:
    v = v_delta(rig.start_driving())[0]
    assert v > 0.0
    rig.send_goal(Pose2D(0.0, 0.0, 0.0), frame='')
    assert controlled_stop(v, rig.drive(12))
    assert rig.status_values()['mode'] == 'idle'
    v = v_delta(rig.start_driving())[0]
    assert rig.spin_until(lambda: rig.cancel.service_is_ready(), 'the cancel service')
    assert rig.result(rig.cancel.call_async(Trigger.Request()), 'the cancel reply').success
    assert controlled_stop(v, rig.drive(12))


def test_a_stale_pose_stops_the_truck_until_poses_return(rig: Rig) -> None:
    assert v_delta(rig.start_driving())[0] > 0.0
    rig.commands.clear()
    stop = rig.spin_until(lambda: next((c for c in rig.commands if v_delta(c)[0] == 0.0),
                                       None), 'a stop command', timeout=2.0)
    assert stop is not None
    status = rig.spin_until(lambda: rig.statuses[-1].level == DiagnosticStatus.ERROR
                            and rig.statuses[-1], 'the fault status')
    assert 'stale pose' in status.message
    answers = rig.drive(RECOVERY_POSES + 1)
    assert v_delta(answers[RECOVERY_POSES // 2])[0] == 0.0     # fixes must agree a while
    assert v_delta(answers[-1])[0] > 0.0
    rig.spin_until(lambda: rig.statuses[-1].level == DiagnosticStatus.OK, 'an OK status')


def test_a_stalled_controller_says_so_and_blames_no_input(rig: Rig) -> None:
    """SIGSTOP for 3 T, three scans, while poses and wheels go on: a stall, not a stale input."""
    v = v_delta(rig.start_driving())[0]
    assert v > 0.5
    faults_seen = int(rig.status_values()['faults_seen'])
    rig.process.proc.send_signal(signal.SIGSTOP)
    try:
        for _ in range(3):                  # three scans; the truck rolls on as commanded
            rig.scan(Pose2D(rig.x, 0.0, 0.0))
            rig.x += v * T
    finally:
        rig.process.proc.send_signal(signal.SIGCONT)
    speeds = [v_delta(a)[0] for a in rig.drive(RECOVERY_POSES + 8)]
    assert speeds[0] < v and 0.0 in speeds and speeds[-1] > 0.0    # stopped, then on again
    log = rig.process.output()
    assert 'stopping the truck: controller stall: the node did not run for' in log
    assert 'stale' not in log[log.rindex('controller stall'):]      # no input blamed
    assert int(rig.status_values()['faults_seen']) == faults_seen + 2   # and "recovering"


def test_stale_feedback_stops_the_truck(rig: Rig) -> None:
    assert v_delta(rig.start_driving())[0] > 0.0
    rig.feedback = False
    try:
        answers = rig.drive(15)
        assert v_delta(answers[-1])[0] == 0.0
        assert 'stale feedback' in rig.statuses[-1].message
    finally:
        rig.feedback = True
    # It drives on: by the laws, or (on the goal's line within 2 m) by the final approach,
    # which first takes its two standing fixes.
    answers = rig.drive(RECOVERY_POSES + 4)
    assert any(v_delta(a)[0] > 0.0 for a in answers[RECOVERY_POSES:])


def test_a_pose_off_the_wheels_stops_the_truck_until_it_is_back_or_accepted(rig: Rig) -> None:
    assert v_delta(rig.start_driving())[0] > 0.0
    off = rig.drive(RECOVERY_POSES + 5, offset=1.0)   # 1 m that the wheels never rolled
    assert v_delta(off[-1])[0] == 0.0
    assert 'pose disagrees with the wheels' in rig.statuses[-1].message
    back = rig.drive(RECOVERY_POSES + 1)   # the offset has gone
    assert v_delta(back[-1])[0] > 0.0
    assert v_delta(rig.drive(5, offset=1.0)[-1])[0] == 0.0    # stopped again, standing
    assert 'pose disagrees' in rig.statuses[-1].message
    rig.accept_pose()
    accepted = rig.drive(2, offset=1.0)                 # the operator's word
    # Trusted again: driving on, or holding if the accepted pose is already at the goal.
    assert rig.statuses[-1].level == DiagnosticStatus.OK
    assert rig.status_values()['mode'] in ('forward', 'holding') and len(accepted) == 2


@pytest.fixture(scope='module')
def guarded(tmp_path_factory) -> Iterator[Rig]:
    """A second controller on simulated time, taking goals only from this test's node."""
    processes = Processes(tmp_path_factory.mktemp('guarded'))
    try:
        r = Rig(processes, 'guarded', {'use_sim_time': True},
                own_params='goal_senders: controller_test')
        # Under load this node's name can reach the controller's graph later than its first
        # goal's grace (DISCOVERY_GRACE): the tests start once a goal has been taken. The
        # first status after a goal can come before the decision (a goal from a sender not
        # yet seen waits for the tick), so the counts of the goals decided tell.
        def taken() -> bool:
            decided = r.goals_decided()
            r.send_goal(Pose2D(0.0, 0.0, 0.0))
            r.spin_until(lambda: r.goals_decided() > decided, 'the goal decided',
                         timeout=DISCOVERY_GRACE + TIMEOUT)
            return int(r.status_values()['goals_accepted']) > 0

        r.spin_until(taken, 'the controller to take a goal from this node')
        yield r
        r.close()
    finally:
        processes.stop_all()


def test_use_sim_time_without_a_clock_still_stops_on_a_stale_pose(guarded: Rig) -> None:
    """Simulated time changes the stamps, never whether the checks run."""
    assert v_delta(guarded.start_driving())[0] > 0.0
    guarded.statuses.clear()
    status = guarded.spin_until(lambda: next(
        (s for s in guarded.statuses if 'stale pose' in s.message), None),
        'the stale-pose fault without /clock', timeout=2.0)
    assert status.level == DiagnosticStatus.ERROR


def test_goals_come_only_from_the_allowed_senders(guarded: Rig) -> None:
    assert guarded.send_goal(Pose2D(1.0, 0.0, 0.0)).level != DiagnosticStatus.WARN
    stranger = RosTestNode('stranger')
    try:
        pub = stranger.node.create_publisher(PoseStamped, f'{guarded.ns}/goal_pose', 10)
        guarded.spin_until(lambda: pub.get_subscription_count() and 'stranger' in [
            name for name, _ in guarded.node.get_node_names_and_namespaces()],
            'the stranger to be known in the graph')


        def refused(goal: Pose2D) -> bool:
            guarded.send_goal(goal)
            return 'not in goal_senders: /stranger' in guarded.status_values()['last_refusal']

        # Until the controller's graph shows the stranger too, a goal is taken: the same goal
        # again, so that one taken then changes nothing; once refused, a new goal is refused.
        guarded.spin_until(lambda: refused(Pose2D(1.0, 0.0, 0.0)),
                           'the goal refused while the stranger publishes')
        assert refused(Pose2D(2.0, 0.0, 0.0))
        values = guarded.status_values()
        assert values['goal_x'] == '1'
    finally:
        stranger.close()


def test_a_second_publisher_of_drive_command_stops_the_truck(rig: Rig) -> None:
    assert v_delta(rig.start_driving())[0] > 0.0
    intruder = RosTestNode('intruder')
    try:
        intruder.node.create_publisher(JointState, f'{rig.ns}/drive_command', 10)
        # Discovery sets how soon: Fast DDS announces a new participant a few times in its
        # first half second, then every 3 s (a loaded machine can miss the first ones).
        status = rig.spin_until(lambda: next(
            (s for s in rig.statuses if 'foreign commander' in s.message), None),
            'the foreign-commander fault')
        assert status.level == DiagnosticStatus.ERROR
        assert v_delta(rig.drive(12)[-1])[0] == 0.0
        assert '/intruder' in rig.statuses[-1].message      # named once the graph knows it
    finally:
        intruder.close()
    answers = rig.drive(RECOVERY_POSES + 2)
    assert v_delta(answers[-1])[0] > 0.0                       # gone: on again


def test_odometry_is_published_in_the_odom_frame(rig: Rig) -> None:
    rig.odom.clear()
    msg = rig.spin_until(lambda: rig.odom and rig.odom[-1], 'an odom message')
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
    q = msg.pose.pose.orientation
    assert q.x == q.y == 0.0 and q.z ** 2 + q.w ** 2 == pytest.approx(1.0)


def test_a_parameter_change_breaking_section_4_is_refused(rig: Rig) -> None:
    assert rig.spin_until(lambda: rig.params.services_are_ready(), 'the parameter services')
    (result,) = rig.result(rig.params.set_parameters([Parameter('k_v2', value=12.0)]),
                           'the parameter reply').results
    assert not result.successful and 'k_v2 = 12 is not < 1/T = 8' in result.reason
    assert rig.result(rig.params.set_parameters([Parameter('k_v1', value=0.3)]),
                      'the parameter reply').results[0].successful
    got = rig.result(rig.params.get_parameters(['k_v1', 'k_v2']), 'the parameter values')
    values = [Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
              for n, v in zip(['k_v1', 'k_v2'], got.values, strict=True)]

    assert values == [0.3, 5.0]


def test_limits_and_pose_checks_are_read_only_at_run_time(rig: Rig) -> None:
    assert rig.spin_until(lambda: rig.params.services_are_ready(), 'the parameter services')
    names = ('limits.a_max', 'limits.delta_rate_max', 'limits.fault_deceleration',
             'pose_timeout', 'feedback_timeout', 'pose_check.slip_angle',
             'pose_check.recovery_time', 'workspace.x_max')
    results = rig.result(rig.params.set_parameters([Parameter(n, value=0.4) for n in names]),
                         'the parameter reply').results
    assert [r.successful for r in results] == [False] * len(names)
    assert all('read-only' in r.reason for r in results), [r.reason for r in results]
    got = rig.result(rig.params.get_parameters(list(names)), 'the parameter values')
    assert [v.double_value for v in got.values] == [PARAMS[n] for n in names]
