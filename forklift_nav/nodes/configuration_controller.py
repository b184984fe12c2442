"""`configuration_controller`: poses and goals in, `drive_command` out, once per pose.

Topics (relative, so the node runs under a namespace):
- `pose` (geometry_msgs/PoseStamped, sensor-data QoS): the NAV200 driver's O_b pose;
- `drive_feedback` (sensor_msgs/JointState, reliable): the PLC bridge's measured wheel speed,
  steering angle and wheel angle, from which the node dead-reckons `odom` and checks every
  pose (`core.supervisor`);
- `goal_pose` (geometry_msgs/PoseStamped, reliable, volatile, as rviz2's "2D Goal Pose");
  an empty frame_id cancels;
- `drive_command` (sensor_msgs/JointState, reliable): steering joint position = delta_d [rad],
  traction joint velocity = v_d / r_r [rad/s], NaN in the unused fields; stamped with the pose
  it answers (or the time of a stop);
- `controller_status` (diagnostic_msgs/DiagnosticStatus): mode, rho, alpha, phi, v_d,
  delta_d and the errors to the goal, readable with a plain echo;
- `odom` (nav_msgs/Odometry, frame `odom`, child `base_link` = O_b, REP-105): the wheel
  odometry, integrated at every feedback sample and published at most once per T (the
  odometry goes on without poses; `odom` needs no more than the pose rate);
- `/diagnostics` at 1 Hz and at once on a change of level; service `~/cancel`
  (std_srvs/Trigger) stops the truck; `~/accept_pose` (std_srvs/Trigger) takes the next fix as
  the truck's pose after an operator has checked it (a fault that the fixes and the wheels
  disagree is otherwise never cleared by a persistent offset).
Goals accepted and refused are logged at most once a second each (`ros.log_throttle`).
The stale-pose and stale-feedback checks run on the steady clock, so `use_sim_time` changes
the stamps, never whether the checks run. Who publishes is read from the graph
(`ros.publisher_check`): another publisher of `drive_command` stops the truck as a fault, and a
goal is refused while `goal_pose` has a publisher that is not in `goal_senders` (when set).
Every gain, limit and tolerance is a parameter; changes that break Section 4's condition (or
any other check of `ControllerConfig`) are refused with the reason, and the old values stay.
"""
from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.drive_joints import DriveJoints, JointStateRefused
from forklift_nav.core.health import ERROR, HealthReport, OK, WARN
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.supervisor import CHECK_PERIOD, Report, Supervisor, SupervisorConfig
from forklift_nav.ros import diagnostics, topic_qos
from forklift_nav.ros.log_throttle import LogThrottle
from forklift_nav.ros.messages import (
    drive_command_message,
    odometry_message,
    read_drive_feedback,
)
from forklift_nav.ros.node_main import run_node
from forklift_nav.ros.parameters import declare, ParameterGuard
from forklift_nav.ros.publisher_check import (
    CommanderCheck,
    describe,
    DISCOVERY_GRACE,
    foreign_publishers,
    graph_publishers,
    Publisher,
    UNKNOWN_NAME,
)

LEVELS = {'ok': OK, 'warn': WARN, 'error': ERROR}
LAST_WORDS_TIMEOUT = 0.5    # [s] for the readers to acknowledge the last zero command


class ConfigurationControllerNode(Node):
    """The thin ROS shell around `Supervisor` and `ConfigurationController`."""

    def __init__(self) -> None:
        super().__init__(CONTROLLER.node)
        values = declare(self, CONTROLLER)
        self.supervisor = Supervisor.from_params(values)
        self._joints = DriveJoints.from_params(values)
        self._guard = ParameterGuard(self, CONTROLLER, values, self._check, self._apply)
        self._last_refusal = ''
        self._accepted_log, self._refused_log = LogThrottle(), LogThrottle()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)

        self._command_pub = self.create_publisher(JointState, 'drive_command', topic_qos.COMMAND)
        self._status_pub = self.create_publisher(DiagnosticStatus, 'controller_status',
                                                 topic_qos.DEFAULT)
        self._odom_pub = self.create_publisher(Odometry, 'odom', topic_qos.DEFAULT)
        # rclpy's executor takes what waits in the order the subscriptions were made: the
        # feedback first, so that a pose and the wheels at its stamp that wait together are
        # taken as the replay takes them from a bag, the wheels before the pose.
        self.create_subscription(JointState, 'drive_feedback', self._on_feedback,
                                 topic_qos.WHEELS_IN)
        self.create_subscription(PoseStamped, 'pose', self._on_pose, topic_qos.MEASUREMENT_IN)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, topic_qos.DEFAULT)
        self._commanders = CommanderCheck(self._command_publishers,
                                          self._command_pub.topic_name,
                                          self.get_fully_qualified_name())
        self._goal_topic = self.resolve_topic_name('goal_pose')
        self._pending_goal: tuple[PoseStamped, float] | None = None
        self.create_service(Trigger, '~/cancel', self._on_cancel)
        self.create_service(Trigger, '~/accept_pose', self._on_accept_pose)
        self._last_odom = -math.inf       # steady time of the last `odom` published
        self._last_awake: float | None = None   # steady time this node last ran a callback
        # The timeouts are checked at every feedback sample (25 Hz) and, should everything go
        # quiet, by one timer that also reads the graph: each wake-up of an rclpy node costs
        # more than the checks themselves.
        self.create_timer(CHECK_PERIOD, self._on_tick, clock=self._steady)
        self._diagnostics = diagnostics.DiagnosticsPublisher(self, self._diagnostic_report)
        self.get_logger().info(
            f"{self._params['law']} law, k_v1={self._params['k_v1']}, "
            f"k_v2={self._params['k_v2']}, T={self._params['period']} s; "
            f"waiting for 'pose' and 'goal_pose' in frame '{self._params['frame_id']}'")

    # --- parameters ----------------------------------------------------------------------

    @property
    def _params(self) -> dict[str, Any]:
        return self._guard.values

    @staticmethod
    def _check(values: dict[str, Any]) -> None:
        """Raise ValueError for values the controller or the joint convention refuses."""
        Supervisor.from_params(values)
        DriveJoints.from_params(values)

    def _apply(self, values: dict[str, Any], _changes: list[Parameter]) -> None:
        self.supervisor.controller.reconfigure(ControllerConfig.from_params(values))
        self.supervisor.config = SupervisorConfig.from_params(values)
        self._joints = DriveJoints.from_params(values)

    # --- messages ------------------------------------------------------------------------

    def _now(self) -> float:
        """Steady seconds: what the timeouts are measured in."""
        return self._steady.now().nanoseconds * 1e-9

    def _command_publishers(self) -> list[Publisher]:
        """The publishers of drive_command; when there is one, it is this node's own.

        Counting is five times cheaper than listing.
        """
        topic = self._command_pub.topic_name
        if self.count_publishers(topic) == 1:
            return [(self.get_name(), self.get_namespace(), ())]
        return graph_publishers(self, topic)

    def _check_commanders(self) -> None:
        """Is this node the only publisher of drive_command? Else stop, as a fault."""
        verdict = self._commanders.check(message=False)
        self.supervisor.set_foreign_commander('' if verdict.accept or verdict.pending
                                              else verdict.reason)

    def _foreign_goal_senders(self) -> tuple[str, bool]:
        """The publishers of goal_pose not in `goal_senders`; whether all are undiscovered.

        A node's name reaches the graph a few milliseconds after its data can.
        """
        allowed = [n.strip() for n in self._params['goal_senders'].split(',') if n.strip()]
        if not allowed:
            return '', False
        foreign = foreign_publishers(graph_publishers(self, self._goal_topic), allowed)
        return (', '.join(describe(p) for p in foreign),
                bool(foreign) and all(p[0] == UNKNOWN_NAME for p in foreign))

    def _on_goal(self, msg: PoseStamped) -> None:
        self._pending_goal = None
        self._decide_goal(msg, self._now() + DISCOVERY_GRACE)

    def _decide_goal(self, msg: PoseStamped, deadline: float) -> None:
        """Take or refuse a goal; one whose sender is not discovered yet waits (the tick)."""
        p, q = msg.pose.position, msg.pose.orientation
        foreign, undiscovered = self._foreign_goal_senders()
        if undiscovered and self._now() < deadline:
            self._pending_goal = (msg, deadline)
            return
        self._pending_goal = None
        if foreign:
            accepted, why = False, self.supervisor.refuse_goal(
                f'goal refused: {self._goal_topic} has publishers not in goal_senders: '
                f'{foreign}')
        else:
            accepted, why = self.supervisor.on_goal(msg.header.frame_id, (p.x, p.y, p.z),
                                                    (q.x, q.y, q.z, q.w))
        line = (self._accepted_log if accepted else self._refused_log)(why)
        if line is not None and accepted:
            self.get_logger().info(line)
        elif line is not None:
            self.get_logger().warning(line)
        self._last_refusal = '' if accepted else why
        self._publish_status()

    def _on_pose(self, msg: PoseStamped) -> None:
        p, q, t = msg.pose.position, msg.pose.orientation, msg.header.stamp
        now = self._awake()
        had_fault = dict(self.supervisor.faults)
        stamp_ns = Time.from_msg(t).nanoseconds
        command = self.supervisor.on_pose(msg.header.frame_id, p.x, p.y,
                                          (q.x, q.y, q.z, q.w), now, stamp_ns or None)
        if command is None:
            self.get_logger().warning(
                f"pose refused (frame '{msg.header.frame_id}', NaN or bad quaternion)",
                throttle_duration_sec=5.0)
            return
        self._log_fault_change(had_fault)
        stamp = msg.header.stamp if (msg.header.stamp.sec or msg.header.stamp.nanosec) else (
            self.get_clock().now().to_msg())
        self._publish_command(command, stamp)
        self._publish_status()

    def _on_feedback(self, msg: JointState) -> None:
        now = self._awake()
        try:
            state = read_drive_feedback(self._joints, msg)
        except JointStateRefused as refusal:
            self.get_logger().warning(f'drive_feedback refused: {refusal}',
                                      throttle_duration_sec=5.0)
            return
        t = msg.header.stamp
        stamp_ns = Time.from_msg(t).nanoseconds or self.get_clock().now().nanoseconds
        had_fault = dict(self.supervisor.faults)
        sample = self.supervisor.on_feedback(state, stamp_ns, now)
        self._log_fault_change(had_fault)
        if sample is None:
            self.get_logger().warning('drive_feedback refused: no finite wheel angle',
                                      throttle_duration_sec=5.0)
            return
        if now - self._last_odom >= self._params['period']:
            self._last_odom = now
            self._odom_pub.publish(odometry_message(
                sample, self.supervisor.controller.config.wheelbase, msg.header.stamp))
        self._check_timeouts(now)

    def _on_tick(self) -> None:
        now = self._awake()
        if self._pending_goal is not None:
            self._decide_goal(*self._pending_goal)
        had_fault = dict(self.supervisor.faults)
        self._check_commanders()
        self._log_fault_change(had_fault)
        self._check_timeouts(now)

    def _awake(self) -> float:
        """Steady seconds now, at the start of a callback; a stall since the last is told.

        The tick runs every CHECK_PERIOD, so a longer gap is time this node did not run.
        rclpy runs the timer first in each wake-up, before the messages that came meanwhile.
        """
        now = self._now()
        if self._last_awake is not None and now - self._last_awake > CHECK_PERIOD:
            had_fault = dict(self.supervisor.faults)
            self.supervisor.on_stall(now - self._last_awake)
            self._log_fault_change(had_fault)
        self._last_awake = now
        return now

    def _check_timeouts(self, now: float) -> None:
        """Any fault at steady time `now`: the next command of its controlled stop, at once.

        Stale poses and stale feedback are found here.
        """
        had_fault = dict(self.supervisor.faults)
        command = self.supervisor.on_tick(now)
        self._log_fault_change(had_fault)
        if command is not None:
            self._publish_command(command, self.get_clock().now().to_msg())
            self._publish_status()

    def _log_fault_change(self, before: dict[str, str]) -> None:
        """Log each kind of fault that starts, and the end of the last; tell it at once.

        The status and /diagnostics go out now, not at their next period.
        """
        after = self.supervisor.faults
        for kind in after.keys() - before.keys():
            self.get_logger().error(f'stopping the truck: {after[kind]}')
        if before and not after:
            self.get_logger().info(f'fault cleared ({", ".join(before)}), driving on')
        if after.keys() != before.keys():
            self._publish_status()
            self._diagnostics.publish()

    def _on_cancel(self, _request: Trigger.Request,
                   response: Trigger.Response) -> Trigger.Response:
        self.supervisor.cancel()
        self.get_logger().info('goal cancelled by ~/cancel')
        self._publish_status()
        response.success, response.message = True, 'goal cancelled, truck stopping'
        return response

    def _on_accept_pose(self, _request: Trigger.Request,
                        response: Trigger.Response) -> Trigger.Response:
        self.supervisor.accept_pose()
        self.get_logger().warning('~/accept_pose: the next NAV200 fix is taken as the pose')
        response.success, response.message = True, 'the next fix is taken as the pose'
        return response

    def _publish_command(self, command: DriveCommand, stamp: Any) -> None:
        self._command_pub.publish(drive_command_message(self._joints,
                                                        command.v, command.delta, stamp))

    # --- status --------------------------------------------------------------------------

    def _status(self) -> HealthReport:
        r: Report = self.supervisor.report()
        sup = self.supervisor
        level = 'error' if r.fault else 'warn' if self._last_refusal else 'ok'
        goal = r.goal or (math.nan, math.nan, math.nan)
        message = r.mode + (f': {r.fault}' if r.fault else '') + (
            f' ({self._last_refusal})' if self._last_refusal and not r.fault else '')
        return HealthReport(
            name='configuration controller', level=LEVELS[level], message=message,
            hardware_id=self.get_fully_qualified_name(),
            values={'mode': r.mode, 'fault': r.fault, 'rho': r.rho, 'alpha': r.alpha,
                    'phi': r.phi, 'v_d': r.command.v, 'delta_d': r.command.delta,
                    'distance_error': r.distance_error, 'heading_error': r.heading_error,
                    'goal_x': goal[0], 'goal_y': goal[1], 'goal_theta': goal[2],
                    'direction_flips': sup.controller.direction_flips,
                    'goals_accepted': sup.goals_accepted, 'goals_refused': sup.goals_refused,
                    'poses_refused': sup.poses_refused, 'last_refusal': sup.last_refusal,
                    'feedback_refused': sup.feedback_refused,
                    'faults': '; '.join(sup.faults.values()), 'faults_seen': sup.faults_seen,
                    'pose_disagreement': sup.pose_check.disagreement,
                    'pose_statistic': sup.pose_check.statistic,
                    'pose_drift': sup.pose_check.drift,
                    'pose_trusted': sup.pose_check.trusted})

    def _publish_status(self) -> None:
        self._status_pub.publish(diagnostics.to_message(self._status(), self.get_name()))

    def _diagnostic_report(self) -> list[HealthReport]:
        return [self._status()]

    def stop_truck(self) -> None:
        """Last words on shutdown: a zero-speed command, held until its readers have it.

        Over UDP a message published just before the process ends can be lost with it; the
        bridge would stop anyway (its command timeout), but a zero it has is a clean stop.
        """
        self.supervisor.cancel()
        self._publish_command(DriveCommand(0.0, self.supervisor.controller.command.delta),
                              self.get_clock().now().to_msg())
        self._command_pub.wait_for_all_acked(Duration(seconds=LAST_WORDS_TIMEOUT))


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav configuration_controller`."""
    return run_node(ConfigurationControllerNode, args, ConfigurationControllerNode.stop_truck,
                    name=CONTROLLER.node)


if __name__ == '__main__':
    raise SystemExit(main())
