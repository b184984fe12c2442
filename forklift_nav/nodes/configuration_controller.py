"""`configuration_controller`: poses and goals in, `drive_command` out, once per pose.

Topics (relative, so the node runs under a namespace):
- `pose` (geometry_msgs/PoseStamped, sensor-data QoS): the NAV200 driver's O_b pose;
- `goal_pose` (geometry_msgs/PoseStamped, reliable, volatile, as rviz2's "2D Goal Pose");
  an empty frame_id cancels;
- `drive_command` (sensor_msgs/JointState, reliable): steering joint position = delta_d [rad],
  traction joint velocity = v_d / r_r [rad/s], NaN in the unused fields; stamped with the pose
  it answers (or the time of a stop);
- `controller_status` (diagnostic_msgs/DiagnosticStatus): mode, rho, alpha, phi, v_d,
  delta_d and the errors to the goal, readable with a plain echo;
- `/diagnostics` at 1 Hz; service `~/cancel` (std_srvs/Trigger) stops the truck.
Every gain, limit and tolerance is a parameter; changes that break Section 4's condition (or
any other check of `ControllerConfig`) are refused with the reason, and the old values stay.
"""
from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.controller import ControllerConfig
from forklift_nav.core.drive_joints import DriveJoints
from forklift_nav.core.health import ERROR, HealthReport, OK, WARN
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.supervisor import Report, Supervisor, SupervisorConfig
from forklift_nav.ros import diagnostics
from forklift_nav.ros.messages import drive_command_message
from forklift_nav.ros.node_main import run_node
from forklift_nav.ros.parameters import declare, ParameterGuard

LEVELS = {'ok': OK, 'warn': WARN, 'error': ERROR}


class ConfigurationControllerNode(Node):
    """The thin ROS shell around `Supervisor` and `ConfigurationController`."""

    def __init__(self) -> None:
        super().__init__(CONTROLLER.node)
        values = declare(self, CONTROLLER)
        self.supervisor = Supervisor.from_params(values)
        self._joints = DriveJoints.from_params(values)
        self._guard = ParameterGuard(self, CONTROLLER, values, self._check, self._apply)
        self._last_refusal = ''

        self._command_pub = self.create_publisher(JointState, 'drive_command', 10)
        self._status_pub = self.create_publisher(DiagnosticStatus, 'controller_status', 10)
        self.create_subscription(PoseStamped, 'pose', self._on_pose, qos_profile_sensor_data)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, QoSProfile(depth=10))
        self.create_service(Trigger, '~/cancel', self._on_cancel)
        self.create_timer(self._params['period'], self._on_tick)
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
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_goal(self, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        accepted, why = self.supervisor.on_goal(msg.header.frame_id, (p.x, p.y, p.z),
                                                (q.x, q.y, q.z, q.w))
        if accepted:
            self.get_logger().info(why)
        else:
            self.get_logger().warning(why)
        self._last_refusal = '' if accepted else why
        self._publish_status()

    def _on_pose(self, msg: PoseStamped) -> None:
        p, q, t = msg.pose.position, msg.pose.orientation, msg.header.stamp
        had_fault = self.supervisor.fault
        stamp_ns = t.sec * 10**9 + t.nanosec
        command = self.supervisor.on_pose(msg.header.frame_id, p.x, p.y,
                                          (q.x, q.y, q.z, q.w), self._now(), stamp_ns or None)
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

    def _on_tick(self) -> None:
        had_fault = self.supervisor.fault
        command = self.supervisor.on_tick(self._now())
        if command is not None:
            self._log_fault_change(had_fault)
            self._publish_command(command, self.get_clock().now().to_msg())
            self._publish_status()

    def _log_fault_change(self, before: str) -> None:
        after = self.supervisor.fault
        if after and after.split(':')[0] != before.split(':')[0]:
            self.get_logger().error(f'stopping the truck: {after}')
        elif before and not after:
            self.get_logger().info(f'fault cleared ({before.split(":")[0]}), driving on')

    def _on_cancel(self, _request: Trigger.Request,
                   response: Trigger.Response) -> Trigger.Response:
        self.supervisor.cancel()
        self.get_logger().info('goal cancelled by ~/cancel')
        self._publish_status()
        response.success, response.message = True, 'goal cancelled, truck stopping'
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
                    'poses_refused': sup.poses_refused, 'last_refusal': sup.last_refusal})

    def _publish_status(self) -> None:
        self._status_pub.publish(diagnostics.to_message(self._status(), self.get_name()))

    def _diagnostic_report(self) -> list[HealthReport]:
        return [self._status()]

    def stop_truck(self) -> None:
        """Last words on shutdown: a zero-speed command."""
        self.supervisor.cancel()
        self._publish_command(DriveCommand(0.0, self.supervisor.controller.command.delta),
                              self.get_clock().now().to_msg())


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav configuration_controller`."""
    return run_node(ConfigurationControllerNode, args, ConfigurationControllerNode.stop_truck,
                    name=CONTROLLER.node)


if __name__ == '__main__':
    raise SystemExit(main())
