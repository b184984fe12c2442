"""ROS 2 driver for the SICK NAV200 reflector positioning sensor: `nav200_driver`.

The rclpy shell around `forklift_nav.nav200.session.Nav200Session`: parameters, the `pose`
and `pose_with_covariance` publishers (the same fix, stamp and frame), the optional
`drive_feedback` speed input and `/diagnostics` (the statuses of
`forklift_nav.nav200.diagnostics` from the session's snapshot). Serial I/O never runs on the
executor: the session's worker publishes each pose itself, right after the reply arrived, and
the executor only serves parameters, feedback and diagnostics.
"""
from __future__ import annotations

from typing import Any

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from forklift_nav.core.drive_joints import DriveJoints, JointStateRefused
from forklift_nav.core.health import HealthReport
from forklift_nav.nav200.diagnostics import health_reports
from forklift_nav.nav200.driver_config import DriverConfig
from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.nav200.session import drive_to_body_velocity, Fix, Nav200Session
from forklift_nav.ports.serial_link import SerialLink
from forklift_nav.ros import topic_qos
from forklift_nav.ros.diagnostics import DiagnosticsPublisher
from forklift_nav.ros.messages import (
    pose_message,
    pose_with_covariance_message,
    read_drive_feedback,
)
from forklift_nav.ros.node_main import run_node
from forklift_nav.ros.parameters import declare, ParameterGuard
from forklift_nav.ros.worker_output import session_log, WorkerPublisher


class Nav200Driver(Node):
    """Publishes the truck's O_b pose from a NAV200 on `pose` (geometry_msgs/PoseStamped)."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NAV200_DRIVER.node, **kwargs)
        p = declare(self, NAV200_DRIVER)
        self._check(p)
        self._joints = DriveJoints.from_params(p)
        self._guard = ParameterGuard(self, NAV200_DRIVER, p, self._check, self._apply)
        publisher = self.create_publisher(PoseStamped, 'pose', topic_qos.MEASUREMENT)
        self._pose_pub = WorkerPublisher(self, publisher, 'the pose')
        self._covariance_pub = WorkerPublisher(
            self, self.create_publisher(PoseWithCovarianceStamped, 'pose_with_covariance',
                                        topic_qos.MEASUREMENT),
            'the pose with covariance')
        self._session = Nav200Session(
            SerialLink(p['port'], p['baudrate'], p['parity']), DriverConfig.from_params(p),
            self._publish, stamp_clock=self.get_clock().now,
            log=session_log(self.get_logger()))
        if p['use_speed_input']:
            self.create_subscription(JointState, 'drive_feedback', self._on_feedback,
                                     topic_qos.MEASUREMENT_IN)
        self._diagnostics = DiagnosticsPublisher(self, self._report, period=1.0,
                                                 watch=self._report)
        self.get_logger().info(f'NAV200 on {p["port"]} at {p["baudrate"]} baud, '
                               f'{p["rate"]:g} Hz, publishing {publisher.topic_name}')
        self._session.start()

    # -- parameters -----------------------------------------------------------------------

    @property
    def _params(self) -> dict[str, Any]:
        return self._guard.values

    @staticmethod
    def _check(p: dict[str, Any]) -> None:
        """Raise ValueError for values the schema's ranges cannot express."""
        if not p['port']:
            raise ValueError('parameter port must name the serial device')
        if not p['frame_id']:
            raise ValueError('parameter frame_id must not be empty')
        DriveJoints.from_params(p)

    def _apply(self, values: dict[str, Any], _changes: list[Parameter]) -> None:
        self._session.reconfigure(DriverConfig.from_params(values))
        self._joints = DriveJoints.from_params(values)

    # -- speed input ----------------------------------------------------------------------

    def _on_feedback(self, msg: JointState) -> None:
        try:
            state = read_drive_feedback(self._joints, msg)
        except JointStateRefused as exc:
            self._session.reject_feedback(f'drive_feedback not used: {exc}')
            return
        self._session.submit_feedback(
            *drive_to_body_velocity(state.v, state.delta, self._params['truck.wheelbase']))

    # -- output ---------------------------------------------------------------------------

    def _publish(self, fix: Fix) -> None:
        """Called from the session's worker thread."""
        frame_id, stamp = self._params['frame_id'], fix.stamp.to_msg()
        self._pose_pub.publish(pose_message(fix.pose, frame_id, stamp))
        self._covariance_pub.publish(pose_with_covariance_message(fix.pose, frame_id, stamp,
                                                                  *fix.variances))

    def _report(self) -> list[HealthReport]:
        p = self._params
        return health_reports(self._session.snapshot(), self._session.config, port=p['port'],
                              baudrate=p['baudrate'], parity=p['parity'])

    def destroy_node(self) -> None:
        """Stop the worker (and close the port) before the node goes; say how publishing went."""
        self._session.stop()
        for publisher in (self._pose_pub, self._covariance_pub):
            self.get_logger().info(publisher.summary())
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console script `nav200_driver`."""
    return run_node(Nav200Driver, args, name=NAV200_DRIVER.node)


if __name__ == '__main__':
    raise SystemExit(main())
