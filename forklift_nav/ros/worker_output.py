"""What a device session's worker thread hands its node: log lines and messages to publish.

Both run on the session's worker, not on the executor, and both must survive the node
shutting down under them.
"""
from __future__ import annotations

from typing import Any

from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.publisher import Publisher

from forklift_nav.core.health import LogLevel, LogLine


def session_log(logger: RcutilsLogger) -> LogLine:
    """A session's `log(level, message)` on a node's logger."""
    def log(level: LogLevel, message: str) -> None:
        # One call site per severity: rclpy refuses a severity change at the same call site.
        if level == 'error':
            logger.error(message)
        elif level == 'warn':
            logger.warning(message)
        else:
            logger.info(message)
    return log


class WorkerPublisher:
    """A publisher used from a worker thread: a failure is logged once, and not at shutdown."""

    def __init__(self, node: Node, publisher: Publisher, what: str) -> None:
        self._node, self._publisher, self._what = node, publisher, what
        self._failed = False

    def publish(self, msg: Any) -> None:
        """Publish `msg`; log the first failure while the context is still up."""
        try:
            self._publisher.publish(msg)
        except Exception as exc:           # rclpy's RCLError/InvalidHandle while shutting down
            if self._node.context.ok() and not self._failed:
                self._failed = True
                self._node.get_logger().error(f'cannot publish {self._what}: {exc}')
