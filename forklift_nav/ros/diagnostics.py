"""`/diagnostics` for the nodes, as diagnostic_updater publishes it (that package is apt-only).

Each node keeps its state in plain Python (`core.health.FaultLog`, counters) and hands this
module a list of `core.health.HealthReport`; this module owns the message types, the topic and
its QoS. Like diagnostic_updater's `force_update`, a change of any task's level is published at
once (checked every `WATCH_PERIOD` with the node's `watch` report, which must be free of side
effects), so that a fault shows within a tenth of a second.
"""
from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from forklift_nav.core.health import ERROR, HealthReport, OK, STALE, WARN

WATCH_PERIOD = 0.1   # [s] how often the levels are looked at between periodic messages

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
    """Publishes the statuses a node reports on `/diagnostics`: every period and on a change.

    Both timers run on the steady clock: with `use_sim_time` and no `/clock`, a node must
    still say that it is in trouble.
    """

    def __init__(self, node: Node, report: Callable[[], list[HealthReport]],
                 period: float = 1.0,
                 watch: Callable[[], list[HealthReport]] | None = None) -> None:
        self._node = node
        self._report = report
        self._levels: list[tuple[str, int]] = []
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(period, self.publish, clock=steady)
        self._watched = watch
        if watch is not None:
            node.create_timer(min(WATCH_PERIOD, period), self._on_watch, clock=steady)

    def publish(self, reports: list[HealthReport] | None = None) -> None:
        """Publish the node's statuses now (also called by the timers)."""
        if not self._node.context.ok():      # shutting down: nothing to say, nowhere to say it
            return
        reports = self._report() if reports is None else reports
        self._levels = [(r.name, r.level) for r in reports]
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [to_message(s, self._node.get_name()) for s in reports]
        self._pub.publish(msg)

    def _on_watch(self) -> None:
        if not self._node.context.ok():
            return
        if [(r.name, r.level) for r in self._watched()] != self._levels:
            self.publish()
