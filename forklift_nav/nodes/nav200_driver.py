"""ROS 2 driver for the SICK NAV200 reflector positioning sensor: `nav200_driver`.

The rclpy shell around `forklift_nav.nav200.session.Nav200Session`: parameters, the `pose`
publisher, the optional `drive_feedback` speed input and `/diagnostics`. Serial I/O never runs
on the executor: the session's worker publishes each pose itself, right after the reply
arrived, and the executor only serves parameters, feedback and diagnostics.
"""
from __future__ import annotations

import math
import time

from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data, qos_profile_system_default
from sensor_msgs.msg import JointState

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D, yaw_to_quaternion
from forklift_nav.core.health import ERROR, FaultLog, HealthReport, OK, WARN
from forklift_nav.nav200.session import (
    BodyVelocity,
    drive_to_body_velocity,
    DriverConfig,
    FAILURES_FOR_ERROR,
    Fix,
    Nav200Session,
    SPEED_TELEGRAMS,
)
from forklift_nav.ports.serial_link import PARITIES, SerialLink
from forklift_nav.ros.diagnostics import DiagnosticsPublisher
from forklift_nav.ros.node_main import run_node


def _floats(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def _ints(low: int, high: int) -> list[IntegerRange]:
    return [IntegerRange(from_value=low, to_value=high, step=1)]


# name: (default, description, read_only, range)
PARAMETERS: dict[str, tuple[object, str, bool, dict]] = {
    'port': ('/dev/nav200', 'serial device of the NAV200 (e.g. a udev symlink)', True, {}),
    'baudrate': (19200, 'baud rate (the NAV200 talks 19200 8E1)', True,
                 {'integer_range': _ints(1200, 230400)}),
    'parity': ('even', 'parity: none, even or odd (the NAV200 uses even)', True,
               {'additional_constraints': 'one of none, even, odd'}),
    'frame_id': ('map', 'header.frame_id of the pose (the reflector layer frame)', False, {}),
    'rate': (10.0, 'position requests per second (Hz)', False,
             {'floating_point_range': _floats(0.5, 25.0)}),
    'timeout': (0.5, 'how long to wait for each reply (s)', False,
                {'floating_point_range': _floats(0.05, 10.0)}),
    'min_quality': (50, 'fixes with a lower quality (0..100) are not published', False,
                    {'integer_range': _ints(0, 100)}),
    'layer': (0, 'reflector layer to position in (PL)', False,
              {'integer_range': _ints(0, 254)}),
    'sliding_mean': (0, 'PN sliding-mean depth; 0 enters positioning with PA', False,
                     {'integer_range': _ints(0, 255)}),
    'mount_x': (0.0, 'scanner head x from O_b in the truck frame (m, forward)', False,
                {'floating_point_range': _floats(-20.0, 20.0)}),
    'mount_y': (0.0, 'scanner head y from O_b in the truck frame (m, left)', False,
                {'floating_point_range': _floats(-20.0, 20.0)}),
    'mount_yaw': (0.0, 'scanner head yaw relative to the truck x axis (rad, CCW)', False,
                  {'floating_point_range': _floats(-math.pi, math.pi)}),
    'use_speed_input': (False, 'give the device the measured speed from drive_feedback', True,
                        {}),
    'speed_telegram': ('Pw', ('Pw (scanner frame + turn rate), PV (layer frame + turn rate) '
                              'or Pv (scanner frame, no turn rate)'), False,
                       {'additional_constraints': 'one of Pv, Pw, PV'}),
    'steering_joint': ('steering_joint', ('drive_feedback joint whose position is the '
                                          'steering angle (rad)'), False, {}),
    'traction_joint': ('traction_joint', ('drive_feedback joint whose velocity is the drive '
                                          'wheel speed (rad/s)'), False, {}),
    'truck.wheel_radius': (0.15, 'drive wheel radius (m)', False,
                     {'floating_point_range': _floats(0.01, 2.0)}),
    'truck.wheelbase': (1.3, 'distance from O_b back to the drive wheel (m)', False,
                  {'floating_point_range': _floats(0.1, 10.0)}),
    'feedback_timeout': (0.5, 'drive_feedback older than this is not used (s)', False,
                         {'floating_point_range': _floats(0.01, 10.0)}),
    'omega_scale': (nav200.OMEGA_COUNTS_PER_RAD_S,
                    'turn-rate counts per rad/s in Pw/PV (uncertain; 32768/pi per the drivers)',
                    False, {'floating_point_range': _floats(1.0, 100000.0)}),
}


class Nav200Driver(Node):
    """Publishes the truck's O_b pose from a NAV200 on `pose` (geometry_msgs/PoseStamped)."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__('nav200_driver', **kwargs)
        for name, (default, description, read_only, extra) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=description, read_only=read_only, **extra))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self._check(p)
        self._params = p
        self._faults = FaultLog()
        self._link = SerialLink(p['port'], p['baudrate'], p['parity'], faults=self._faults)
        self._pose_pub = self.create_publisher(PoseStamped, 'pose', qos_profile_system_default)
        self._feedback: BodyVelocity | None = None
        self._feedback_messages = 0
        if p['use_speed_input']:
            self.create_subscription(JointState, 'drive_feedback', self._on_feedback,
                                     qos_profile_sensor_data)
        self._publish_failed = False
        self._session = Nav200Session(
            self._link, self._config(p), self._publish, stamp_clock=self.get_clock().now,
            speed_source=lambda: self._feedback, log=self._log_line)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self._diagnostics = DiagnosticsPublisher(self, self._report, period=1.0)
        self.get_logger().info(f'NAV200 on {p["port"]} at {p["baudrate"]} baud, '
                               f'{p["rate"]:g} Hz, publishing {self._pose_pub.topic_name}')
        self._session.start()

    # -- parameters -----------------------------------------------------------------------

    @staticmethod
    def _check(p: dict[str, object]) -> None:
        """Raise ValueError for values the descriptors cannot express."""
        if not p['port']:
            raise ValueError('parameter port must name the serial device')
        if p['parity'] not in PARITIES:
            raise ValueError(f'parameter parity must be one of {sorted(PARITIES)}, '
                             f'not {p["parity"]!r}')
        if p['speed_telegram'] not in SPEED_TELEGRAMS:
            raise ValueError(f'parameter speed_telegram must be one of {SPEED_TELEGRAMS}, '
                             f'not {p["speed_telegram"]!r}')
        if not p['frame_id']:
            raise ValueError('parameter frame_id must not be empty')

    @staticmethod
    def _config(p: dict[str, object]) -> DriverConfig:
        return DriverConfig(
            rate=p['rate'], timeout=p['timeout'], min_quality=p['min_quality'],
            layer=p['layer'], sliding_mean=p['sliding_mean'],
            mount=Pose2D(p['mount_x'], p['mount_y'], p['mount_yaw']),
            use_speed_input=p['use_speed_input'], speed_telegram=p['speed_telegram'],
            omega_scale=p['omega_scale'], feedback_timeout=p['feedback_timeout'])

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        candidate = dict(self._params)
        candidate.update({param.name: param.value for param in params})
        try:
            self._check(candidate)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, params: list[Parameter]) -> None:
        self._params.update({param.name: param.value for param in params})
        old = self._session.config
        new = self._config(self._params)
        self._session.config = new
        if (new.layer, new.sliding_mean) != (old.layer, old.sliding_mean):
            self._session.request_reinit()
        changed = ', '.join(f'{param.name}={param.value}' for param in params)
        self.get_logger().info(f'parameters changed: {changed}')

    # -- speed input ----------------------------------------------------------------------

    def _on_feedback(self, msg: JointState) -> None:
        p = self._params
        try:
            steering = msg.position[msg.name.index(p['steering_joint'])]
            wheel = msg.velocity[msg.name.index(p['traction_joint'])]
        except (ValueError, IndexError):
            self._faults.record('feedback', f'drive_feedback lacks {p["steering_joint"]} '
                                            f'position or {p["traction_joint"]} velocity')
            return
        if not (math.isfinite(steering) and math.isfinite(wheel)):
            self._faults.record('feedback', 'drive_feedback has a non-finite steering angle '
                                            'or wheel speed')
            return
        vx, vy, omega = drive_to_body_velocity(wheel, steering, p['truck.wheel_radius'],
                                               p['truck.wheelbase'])
        self._feedback = BodyVelocity(vx, vy, omega, time.monotonic())
        self._feedback_messages += 1
        self._faults.clear('feedback')

    # -- output ---------------------------------------------------------------------------

    def _publish(self, fix: Fix) -> None:
        """Called from the session's worker thread."""
        msg = PoseStamped()
        msg.header.stamp = fix.stamp.to_msg()
        msg.header.frame_id = self._params['frame_id']
        msg.pose.position.x = fix.pose.x
        msg.pose.position.y = fix.pose.y
        q = msg.pose.orientation
        q.x, q.y, q.z, q.w = yaw_to_quaternion(fix.pose.theta)
        try:
            self._pose_pub.publish(msg)
        except RuntimeError as exc:  # rclpy's RCLError/InvalidHandle while shutting down
            if self.context.ok() and not self._publish_failed:
                self._publish_failed = True
                self.get_logger().error(f'cannot publish the pose: {exc}')

    def _log_line(self, level: str, message: str) -> None:
        # One call site per severity: rclpy refuses a severity change at the same call site.
        if level == 'warn':
            self.get_logger().warning(message)
        else:
            self.get_logger().info(message)

    def _report(self) -> list[HealthReport]:
        s, link, p = self._session, self._link, self._params
        hardware_id = p['port']
        faults = self._faults
        if not link.is_open:
            level, message = ERROR, f'disconnected: {link.last_error or "not opened yet"}'
        elif s.consecutive_failures >= FAILURES_FOR_ERROR:
            level, message = ERROR, f'{s.consecutive_failures} requests in a row failed'
        elif s.state != Nav200Session.POSITIONING or s.consecutive_failures:
            level, message = WARN, f'{s.state}, recovering'
        else:
            level, message = OK, 'positioning'
        statuses = [HealthReport('serial link', level, message, hardware_id, {
            'port': p['port'], 'baudrate': p['baudrate'], 'parity': p['parity'],
            'connected': link.is_open, 'state': s.state, 'device_version': s.version,
            'bytes_rx': link.bytes_rx, 'bytes_tx': link.bytes_tx,
            'position_requests': s.polls, 'frames_ok': s.frames_ok,
            'timeouts': s.timeouts, 'bcc_errors': s.bcc_errors,
            'device_errors': s.device_errors, 'last_device_error': s.last_device_error,
            'unexpected_replies': s.unexpected_replies,
            'discarded_bytes': s.discarded_bytes, 'port_errors': faults.count('port'),
            'reconnects': max(0, link.opens - 1), 'consecutive_failures':
            s.consecutive_failures, 'last_error': link.last_error})]

        target = p['rate']
        actual = s.rate.rate()
        low, high = 0.9 * target, 1.1 * target
        if s.rate.total == 0 or actual == 0.0:
            level, message = ERROR, 'No events recorded.'
        elif actual < low:
            level, message = WARN, 'Frequency too low.'
        elif actual > high:
            level, message = WARN, 'Frequency too high.'
        else:
            level, message = OK, 'Desired frequency met'
        statuses.append(HealthReport('pose rate', level, message, hardware_id, {
            'Events since startup': s.rate.total,
            'Duration of window (s)': s.rate.window, 'Actual frequency (Hz)': actual,
            'Target frequency (Hz)': target, 'Minimum acceptable frequency (Hz)': low,
            'Maximum acceptable frequency (Hz)': high}))

        last = s.last_position
        if last is None:
            level, message = ERROR, 'no position reply yet'
        elif not last.is_valid:
            level, message = ERROR, f'no valid fix (quality {last.quality})'
        elif last.quality < p['min_quality']:
            level, message = WARN, f'quality {last.quality} below min_quality'
        else:
            level, message = OK, f'quality {last.quality}, {last.reflectors} reflectors'
        age = time.monotonic() - s.last_fix_time if s.last_fix_time is not None else -1.0
        statuses.append(HealthReport('position quality', level, message, hardware_id, {
            'last_quality': last.quality if last else '', 'last_reflectors':
            last.reflectors if last else '', 'min_quality': p['min_quality'],
            'fixes_published': s.fixes, 'invalid_fixes': s.invalid_fixes,
            'low_quality_fixes': s.low_quality_fixes, 'last_fix_age_s': age}))

        if p['use_speed_input']:
            feedback = self._feedback
            feedback_age = time.monotonic() - feedback.received if feedback else -1.0
            if feedback is None or feedback_age > p['feedback_timeout']:
                level, message = WARN, 'no fresh drive_feedback: sending PP'
            else:
                level, message = OK, f'sending {p["speed_telegram"]}'
            sent = s.last_speed_sent
            statuses.append(HealthReport('speed input', level, message, hardware_id, {
                'speed_telegram': p['speed_telegram'], 'feedback_messages':
                self._feedback_messages, 'feedback_age_s': feedback_age,
                'feedback_errors': faults.count('feedback'), 'speed_requests':
                s.speed_requests, 'last_vx': sent[0] if sent else '',
                'last_vy': sent[1] if sent else '',
                'last_omega': sent[2] if sent and sent[2] is not None else ''}))
        return statuses

    def destroy_node(self) -> None:
        """Stop the worker (and close the port) before the node goes."""
        self._session.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console script `nav200_driver`."""
    return run_node(Nav200Driver, args, name='nav200_driver')


if __name__ == '__main__':
    raise SystemExit(main())
