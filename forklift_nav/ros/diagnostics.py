"""`/diagnostics` for the nodes, as diagnostic_updater publishes it (that package is apt-only).

Each node keeps its state in plain Python (`core.health.FaultLog`, counters) and hands this
module a list of `core.health.HealthReport` once a second; this module owns the message types,
the topic and its QoS.
"""
from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from forklift_nav.core.health import ERROR, HealthReport, OK, STALE, WARN

_LEVELS = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN,
           ERROR: DiagnosticStatus.ERROR, STALE: DiagnosticStatus.STALE}


def _format(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def to_message(status: HealthReport, node_name: str) -> DiagnosticStatus:
    """Build a DiagnosticStatus named "<node>: <task>" (diagnostic_updater's convention)."""
    return DiagnosticStatus(
        level=_LEVELS[status.level], name=f'{node_name}: {status.name}',
        message=status.message, hardware_id=status.hardware_id,
        values=[KeyValue(key=k, value=_format(v)) for k, v in status.values.items()])


class DiagnosticsPublisher:
    """Publishes the statuses a node reports on `/diagnostics` at a fixed period."""

    def __init__(self, node: Node, report: Callable[[], list[HealthReport]],
                 period: float = 1.0) -> None:
        self._node = node
        self._report = report
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._timer = node.create_timer(period, self.publish)

    def publish(self) -> None:
        """Publish the node's statuses now (also called by the timer)."""
        if not self._node.context.ok():      # shutting down: nothing to say, nowhere to say it
            return
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [to_message(s, self._node.get_name()) for s in self._report()]
        self._pub.publish(msg)
