"""ROS 2 node `plc_bridge`: `drive_command` to the PLC over RS-232, the PLC's feedback back.

The rclpy shell around `forklift_nav.plc.session.PlcSession`, whose worker thread owns the
port (commands, feedback, re-opening): the executor only runs the subscription, the parameter
services, /diagnostics (`forklift_nav.plc.diagnostics`) and the commander check, so it never
waits on serial I/O. `drive_command` is taken only from the `commander` node, the topic's
sole publisher (`forklift_nav.ros.publisher_check`), checked on every message and at 10 Hz.
See docs/plc_bridge.md for parameters, topics and diagnostics.
"""
from __future__ import annotations

from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from forklift_nav.core.drive_joints import DriveState, JointStateRefused
from forklift_nav.core.health import LogLevel
from forklift_nav.plc.diagnostics import health_reports
from forklift_nav.plc.parameters import PLC_BRIDGE
from forklift_nav.plc.protocol import Feedback
from forklift_nav.plc.session import BridgeConfig, PlcSession
from forklift_nav.ros import topic_qos
from forklift_nav.ros.diagnostics import DiagnosticsPublisher
from forklift_nav.ros.messages import drive_feedback_message, read_drive_command
from forklift_nav.ros.node_main import run_node
from forklift_nav.ros.parameters import declare, ParameterGuard
from forklift_nav.ros.publisher_check import CommanderCheck, fully_qualified, graph_publishers
from forklift_nav.ros.worker_output import session_log, WorkerPublisher

COMMANDER_CHECK_PERIOD = 0.1    # [s] the graph is checked this often, besides every message


class PlcBridge(Node):
    """The node; `close()` stops the session, which sends the last safe frame."""

    def __init__(self) -> None:
        super().__init__(PLC_BRIDGE.node)
        values = declare(self, PLC_BRIDGE)
        port, baudrate = values['port'], values['baudrate']
        config = BridgeConfig.from_params(values)
        self._guard = ParameterGuard(self, PLC_BRIDGE, values, BridgeConfig.from_params,
                                     self._apply_parameters)
        self._feedback_pub = WorkerPublisher(
            self, self.create_publisher(JointState, 'drive_feedback', topic_qos.MEASUREMENT),
            'drive_feedback')
        self._log = session_log(self.get_logger())
        self._session = PlcSession(port, baudrate, config, self._publish_feedback,
                                   log=self._log_and_tell)
        subscription = self.create_subscription(JointState, 'drive_command',
                                                self._on_drive_command, topic_qos.COMMAND)
        topic = subscription.topic_name                 # resolved: namespace and remapping
        self._commander = CommanderCheck(
            lambda: graph_publishers(self, topic), topic,
            fully_qualified(self.get_namespace(), values['commander']))
        self.create_timer(COMMANDER_CHECK_PERIOD, self._check_commander)
        self._diagnostics = DiagnosticsPublisher(
            self, lambda: health_reports(self._session.snapshot()),
            values['diagnostic_updater.period'],
            watch=lambda: health_reports(self._session.snapshot(consume=False)))
        self._session.start()
        self.get_logger().info(f'PLC link on {port} at {baudrate} bit/s, '
                               f'{config.send_rate:g} Hz command frames; drive_command from '
                               f'{self._commander.commander} only')

    def _log_and_tell(self, level: LogLevel, message: str) -> None:
        """Log a session's line (from its worker, once started); tell an error at once.

        An error goes to /diagnostics now, not at the next period.
        """
        self._log(level, message)
        if level == 'error':
            self._diagnostics.publish(health_reports(self._session.snapshot(consume=False)))

    def _apply_parameters(self, values: dict[str, Any], _changes: list[Parameter]) -> None:
        self._session.configure(BridgeConfig.from_params(values))

    def _check_commander(self, message: bool = False) -> bool:
        """Apply the one-commander rule now; whether a message may be used.

        A fault blocks the session (a controlled stop); only a clean verdict lifts it, after
        which the session waits for a zero-speed command. A pending verdict (discovery still
        behind) changes nothing but drops the message.
        """
        verdict = self._commander.check(message)
        if verdict.accept:
            self._session.block('')
        elif verdict.blocked:
            self._session.block(verdict.reason)
        return verdict.accept

    def _on_drive_command(self, msg: JointState) -> None:
        if not self._check_commander(message=True):
            return
        try:
            v, delta = read_drive_command(self._session.config.joints, msg)
        except JointStateRefused as refusal:
            self._session.refuse(refusal)
            return
        self._session.submit(v, delta)

    def _publish_feedback(self, state: DriveState, _feedback: Feedback) -> None:
        """From the session's worker, for every feedback frame: stamped at its arrival."""
        self._feedback_pub.publish(drive_feedback_message(
            self._session.config.joints, state, self.get_clock().now().to_msg()))

    def close(self) -> None:
        """Last words: zero speed with ENABLE off, the port closed, the outcome logged."""
        self._session.stop()
        self.get_logger().info(self._feedback_pub.summary())


def main(args: list[str] | None = None) -> int:
    """Entry point of the `plc_bridge` console script."""
    return run_node(PlcBridge, args, PlcBridge.close, name=PLC_BRIDGE.node)


if __name__ == '__main__':
    raise SystemExit(main())
