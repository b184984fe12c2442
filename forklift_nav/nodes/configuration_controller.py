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
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.controller import ControllerConfig
from forklift_nav.core.health import ERROR, HealthReport, OK, WARN
from forklift_nav.core.supervisor import Report, Supervisor, SupervisorConfig
from forklift_nav.params.params_file import node_params
from forklift_nav.ros import diagnostics
from forklift_nav.ros.node_main import run_node

NODE = 'configuration_controller'
# name: (description, lower bound, upper bound); bounds None = not a number parameter.
DESCRIPTIONS: dict[str, tuple[str, float | None, float | None]] = {
    'law': ('robust (79)-(85) or nominal (51)-(55)', None, None),
    'period': ('T [s], the pose period the gain condition is checked against', 0.01, 1.0),
    'k_v1': ('k_v1 [1/s] of (44)', 0.0, 10.0),
    'k_v2': ('k_v2 [1/s] of (45); 2 k_v1 < k_v2 < 1/T', 0.0, 100.0),
    'k_v3': ('k_v3 [m/s], bound of the robust term (74)-(75)', 0.0, 2.0),
    'epsilon': ('epsilon [1/s], boundary layer of (74)-(75)', 0.0, 1.0),
    'k_bar': ('bound of the modelling errors; 2 k_bar < 2 k_v1', 0.0, 10.0),
    'k_theta': ('heading gain [1/s] when turning in place; k_theta T < 1', 0.0, 100.0),
    'phi_max': ("|phi| saturation in alpha'", 0.0, 1e9),
    'xy_tolerance': ('goal reached: position [m]', 0.0, 1.0),
    'yaw_tolerance': ('goal reached: heading [rad]', 0.0, 1.0),
    'settle_time': ('the pose is held within the tolerance this long [s]', 0.0, 10.0),
    'final_radius': ('below it the laws give way to the final approach [m]; 0: laws only',
                     0.0, 10.0),
    'hold_samples': ('poses averaged while standing in the final approach', 1, 100),
    'approach_speed': ('speed of the straight final approach [m/s]', 0.0, 2.0),
    'direction_hysteresis': ('|alpha| past pi/2 before the direction flips [rad]', 0.0, 1.5),
    'direction_confirm': ('samples past the hysteresis before the direction flips', 1, 100),
    'escape_speed': ('v_epsilon of Remark 2 [m/s]', 0.0, 1.0),
    'escape_time': ('t_epsilon of Remark 2 [s]', 0.0, 10.0),
    'progress_timeout': ('without rho falling 10 %, fall back to turn-drive-turn [s]',
                         0.0, 600.0),
    'frame_id': ('frame of poses and goals; goals in other frames are refused', None, None),
    'pose_timeout': ('no pose for this long: stop and report a fault [s]', 0.0, 10.0),
    'jump_margin': ('a pose further than v_max dt 1.5 + this from the last: stop [m]',
                    0.0, 10.0),
    'workspace.x_min': ('goals with x below are refused [m]', -1e6, 1e6),
    'workspace.x_max': ('goals with x above are refused [m]', -1e6, 1e6),
    'workspace.y_min': ('goals with y below are refused [m]', -1e6, 1e6),
    'workspace.y_max': ('goals with y above are refused [m]', -1e6, 1e6),
    'truck.wheelbase': ('l [m], O_b to the drive wheel', 0.1, 10.0),
    'truck.wheel_radius': ('r_r [m] of the drive wheel', 0.01, 1.0),
    'limits.v_max': ('|v| limit [m/s]', 0.0, 10.0),
    'limits.a_max': ('|dv/dt| limit [m/s^2]', 0.0, 1000.0),
    'limits.delta_max': ('|delta| limit [rad]', 0.0, 1.5718),
    'limits.delta_rate_max': ('|d delta/dt| limit [rad/s]', 0.0, 1000.0),
    'limits.steering_error_max': ('no wheel speed while the wheel is this far off [rad]',
                                  0.0, 1.5708),
    'limits.turn_rate_max': ('|dtheta/dt| when turning in place [rad/s]', 0.0, 10.0),
    'traction_joint': ('joint name of the drive wheel in drive_command', None, None),
    'steering_joint': ('joint name of the steering in drive_command', None, None),
}
LEVELS = {'ok': OK, 'warn': WARN, 'error': ERROR}


def _descriptor(name: str, default: Any) -> ParameterDescriptor:
    text, lo, hi = DESCRIPTIONS[name]
    descriptor = ParameterDescriptor(description=text, read_only=name == 'frame_id')
    if isinstance(default, float):
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                              to_value=float(hi))]
    elif isinstance(default, int) and not isinstance(default, bool):
        descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi))]
    return descriptor


class ConfigurationControllerNode(Node):
    """The thin ROS shell around `Supervisor` and `ConfigurationController`."""

    def __init__(self) -> None:
        super().__init__(NODE)
        defaults = {k: v for k, v in node_params(NODE).items() if k in DESCRIPTIONS}
        defaults.setdefault('traction_joint', 'traction_joint')
        defaults.setdefault('steering_joint', 'steering_joint')
        for name, default in defaults.items():
            self.declare_parameter(name, default, _descriptor(name, default))
        self._params = {name: self.get_parameter(name).value for name in defaults}
        self.supervisor = Supervisor.from_params(self._params)
        self._last_refusal = ''
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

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

    def _candidate(self, changes: list[Parameter]) -> dict[str, Any]:
        return {**self._params, **{p.name: p.value for p in changes}}

    def _validate(self, changes: list[Parameter]) -> SetParametersResult:
        try:
            params = self._candidate(changes)
            ControllerConfig.from_params(params)
            SupervisorConfig.from_params(params)
        except (ValueError, KeyError, TypeError) as exc:
            self.get_logger().warning(f'parameter change refused: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, changes: list[Parameter]) -> None:
        self._params = self._candidate(changes)
        self.supervisor.controller.reconfigure(ControllerConfig.from_params(self._params))
        self.supervisor.config = SupervisorConfig.from_params(self._params)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in changes))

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
        p, q = msg.pose.position, msg.pose.orientation
        had_fault = self.supervisor.fault
        command = self.supervisor.on_pose(msg.header.frame_id, p.x, p.y,
                                          (q.x, q.y, q.z, q.w), self._now())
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
        msg = JointState()
        msg.header.stamp = stamp
        msg.header.frame_id = 'base_link'
        msg.name = [self._params['steering_joint'], self._params['traction_joint']]
        msg.position = [command.delta, math.nan]
        msg.velocity = [math.nan, command.v / self._params['truck.wheel_radius']]
        self._command_pub.publish(msg)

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
                    name=NODE)


if __name__ == '__main__':
    raise SystemExit(main())
