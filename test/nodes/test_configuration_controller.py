"""The real `configuration_controller` process through rclpy and DDS.

A test node plays the NAV200 driver (poses at 10 Hz) and the user (goals, the cancel service,
parameter changes) and checks what the controller publishes.
"""
from __future__ import annotations

from collections.abc import Iterator
import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from process_harness import Processes, ros_args
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_system_default, QoSProfile
from ros_harness import namespace, RosTestNode
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from forklift_nav.core.geometry import Pose2D, yaw_to_quaternion
from forklift_nav.core.supervisor import Supervisor
from forklift_nav.params.params_file import default_params_file, node_params

pytestmark = pytest.mark.dds
PARAMS = node_params('configuration_controller')
R = PARAMS['truck.wheel_radius']


class Rig(RosTestNode):
    """The controller process and a test node wired to its topics."""

    def __init__(self, processes: Processes) -> None:
        super().__init__('controller_test')
        self.ns = namespace('cc')
        self.process = processes.start('configuration_controller', *ros_args(
            self.ns, params_file=default_params_file()))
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
        self.cancel = node.create_client(Trigger, f'{self.ns}/configuration_controller/cancel')
        self.params = AsyncParameterClient(node, f'{self.ns}/configuration_controller')
        self.spin_until(lambda: self.pose_pub.get_subscription_count()
                        and self.goal_pub.get_subscription_count()
                        and self.node.count_publishers(f'{self.ns}/drive_command'),
                        'the controller to start')
        self.stamp_ns = 1_000_000_000

    def pose_msg(self, pose: Pose2D, frame: str = 'map') -> PoseStamped:
        msg = PoseStamped()
        self.stamp_ns += 100_000_000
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

    def drive(self, pose: Pose2D, samples: int) -> list[JointState]:
        """Publish the same pose `samples` times at 10 Hz; the commands that answer them."""
        answers = []
        for _ in range(samples):
            msg = self.pose_msg(pose)
            self.commands.clear()
            self.pose_pub.publish(msg)
            answer = self.spin_until(lambda m=msg: next(
                (c for c in self.commands if c.header.stamp == m.header.stamp), None),
                'the command answering a pose')
            answers.append(answer)
            self.spin_for(0.1 - 0.01)
        return answers

    def status_values(self) -> dict[str, str]:
        return {kv.key: kv.value for kv in self.statuses[-1].values}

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



def v_delta(command: JointState) -> tuple[float, float]:
    assert command.name == ['steering_joint', 'traction_joint']
    assert math.isnan(command.position[1]) and math.isnan(command.velocity[0])
    return command.velocity[1] * R, command.position[0]


def test_one_command_per_pose_as_the_core_computes_it(rig: Rig) -> None:
    status = rig.send_goal(Pose2D(0.0, 0.0, 0.0))
    assert status.message == 'starting'
    offline = Supervisor.from_params(PARAMS)
    offline.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))
    poses = [Pose2D(-3.0 + 0.02 * k, 0.1, 0.05) for k in range(15)]
    for k, pose in enumerate(poses):
        (answer,) = rig.drive(pose, 1)
        expected = offline.on_pose('map', pose.x, pose.y, yaw_to_quaternion(pose.theta),
                                   0.1 * k)
        assert v_delta(answer) == pytest.approx(tuple(expected), abs=1e-12)
    assert v_delta(answer)[0] > 0.2
    values = rig.status_values()
    assert values['mode'] == 'forward' and float(values['rho']) == pytest.approx(
        math.hypot(poses[-1].x, 0.1), rel=1e-5)


@pytest.mark.parametrize('frame, goal, quaternion, words', [
    ('odom', Pose2D(1.0, 0.0, 0.0), None, "frame 'odom' is not 'map'"),
    ('map', Pose2D(math.nan, 0.0, 0.0), None, 'not a finite number'),
    ('map', Pose2D(1.0, 0.0, 0.0), (0.0, 0.0, 0.5, 0.5), 'not a unit rotation about z'),
    ('map', Pose2D(1.0, 0.0, 0.0), (0.7071068, 0.0, 0.0, 0.7071068), 'not a unit rotation'),
    ('map', Pose2D(80.0, 0.0, 0.0), None, 'outside the workspace'),
])
def test_a_refused_goal_leaves_the_truck_as_it_was(rig: Rig, frame, goal, quaternion,
                                                   words) -> None:
    rig.send_goal(Pose2D(0.0, 0.0, 0.0))
    before = rig.drive(Pose2D(-3.0, 0.0, 0.0), 3)[-1]
    status = rig.send_goal(goal, frame, quaternion)
    assert status.level == DiagnosticStatus.WARN and words in status.message
    after = rig.drive(Pose2D(-3.0, 0.0, 0.0), 1)[0]
    assert rig.status_values()['goal_x'] == '0' and v_delta(after)[0] >= v_delta(before)[0]


def test_an_empty_frame_goal_and_the_cancel_service_stop_the_truck(rig: Rig) -> None:
    rig.send_goal(Pose2D(0.0, 0.0, 0.0))
    assert v_delta(rig.drive(Pose2D(-3.0, 0.0, 0.0), 5)[-1])[0] > 0.0
    rig.send_goal(Pose2D(0.0, 0.0, 0.0), frame='')
    assert v_delta(rig.drive(Pose2D(-3.0, 0.0, 0.0), 1)[0])[0] == 0.0
    assert rig.status_values()['mode'] == 'idle'
    rig.send_goal(Pose2D(0.0, 0.0, 0.0))
    rig.drive(Pose2D(-3.0, 0.0, 0.0), 5)
    assert rig.spin_until(lambda: rig.cancel.service_is_ready(), 'the cancel service')
    assert rig.result(rig.cancel.call_async(Trigger.Request()), 'the cancel reply').success
    assert v_delta(rig.drive(Pose2D(-3.0, 0.0, 0.0), 1)[0])[0] == 0.0


def test_a_stale_pose_stops_the_truck_until_poses_return(rig: Rig) -> None:
    rig.send_goal(Pose2D(0.0, 0.0, 0.0))
    assert v_delta(rig.drive(Pose2D(-3.0, 0.0, 0.0), 5)[-1])[0] > 0.0
    rig.commands.clear()
    stop = rig.spin_until(lambda: next((c for c in rig.commands if v_delta(c)[0] == 0.0),
                                       None), 'a stop command', timeout=2.0)
    assert stop is not None
    status = rig.spin_until(lambda: rig.statuses[-1].level == DiagnosticStatus.ERROR
                            and rig.statuses[-1], 'the fault status')
    assert 'stale pose' in status.message
    answers = rig.drive(Pose2D(-3.0, 0.0, 0.0), 5)
    assert v_delta(answers[-1])[0] > 0.0
    rig.spin_until(lambda: rig.statuses[-1].level == DiagnosticStatus.OK, 'an OK status')


def test_a_pose_jump_stops_the_truck(rig: Rig) -> None:
    rig.send_goal(Pose2D(0.0, 0.0, 0.0))
    assert v_delta(rig.drive(Pose2D(-3.0, 0.0, 0.0), 5)[-1])[0] > 0.0
    jumped = rig.drive(Pose2D(-1.0, 0.0, 0.0), 1)[0]
    assert v_delta(jumped)[0] == 0.0
    rig.spin_until(lambda: 'pose jump' in rig.statuses[-1].message, 'the fault status')
    answers = rig.drive(Pose2D(-1.0, 0.0, 0.0), 6)
    assert v_delta(answers[2])[0] == 0.0             # still distrusted
    assert v_delta(answers[-1])[0] > 0.0             # five consistent poses: on again


def test_a_parameter_change_breaking_section_4_is_refused(rig: Rig) -> None:
    assert rig.spin_until(lambda: rig.params.services_are_ready(), 'the parameter services')
    (result,) = rig.result(rig.params.set_parameters([Parameter('k_v2', value=12.0)]),
                           'the parameter reply').results
    assert not result.successful and 'k_v2 = 12 is not < 1/T = 10' in result.reason
    assert rig.result(rig.params.set_parameters([Parameter('k_v1', value=0.3)]),
                      'the parameter reply').results[0].successful
    got = rig.result(rig.params.get_parameters(['k_v1', 'k_v2']), 'the parameter values')
    values = [Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
              for n, v in zip(['k_v1', 'k_v2'], got.values, strict=True)]

    assert values == [0.3, 5.0]


def test_limits_and_pose_checks_are_read_only_at_run_time(rig: Rig) -> None:
    assert rig.spin_until(lambda: rig.params.services_are_ready(), 'the parameter services')
    names = ('limits.a_max', 'limits.delta_rate_max', 'pose_timeout', 'workspace.x_max')
    results = rig.result(rig.params.set_parameters([Parameter(n, value=1.9) for n in names]),
                         'the parameter reply').results
    assert [r.successful for r in results] == [False] * len(names)
    assert all('read-only' in r.reason for r in results), [r.reason for r in results]
    got = rig.result(rig.params.get_parameters(list(names)), 'the parameter values')
    assert [v.double_value for v in got.values] == [1.0, 1.5, 0.3, 50.0]
