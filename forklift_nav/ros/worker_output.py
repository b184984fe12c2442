"""What a device session's worker thread hands its node: log lines and messages to publish.

Both run on the session's worker, not on the executor, and both must survive the node
shutting down under them. A publish holds the GIL for as long as it takes, and the session's
serial timing with it, so `WorkerPublisher` times every one: a publish longer than `SLOW` is
logged (each time the longest so far doubles), and `summary` is the node's last word on them
(docs/real_time.md).
"""
from __future__ import annotations

import time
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


SLOW = 0.02     # [s] a publish this long stands the session's serial link for as long


class WorkerPublisher:
    """A publisher used from a worker thread: a failure is logged once, and not at shutdown."""

    def __init__(self, node: Node, publisher: Publisher, what: str) -> None:
        self._node, self._publisher, self._what = node, publisher, what
        self._failed = False
        self.count = 0
        self.slow = 0                # publishes longer than SLOW
        self.longest = 0.0           # [s]
        self._reported = SLOW

    def summary(self) -> str:
        """The publishes so far, in one line."""
        return (f'publish of {self._what}: {self.count} times, the longest '
                f'{self.longest * 1e3:.1f} ms, {self.slow} over {SLOW * 1e3:.0f} ms')

    def publish(self, msg: Any) -> None:
        """Publish `msg`; log the first failure while the context is still up."""
        start = time.monotonic()
        try:
            self._publisher.publish(msg)
            self._timed(time.monotonic() - start)
        except Exception as exc:           # rclpy's RCLError/InvalidHandle while shutting down
            if self._node.context.ok() and not self._failed:
                self._failed = True
                self._node.get_logger().error(f'cannot publish {self._what}: {exc}')

    def _timed(self, seconds: float) -> None:
        self.count += 1
        self.longest = max(self.longest, seconds)
        if seconds > SLOW:
            self.slow += 1
            if seconds > self._reported:
                self._reported = 2.0 * seconds
                self._node.get_logger().warning(
                    f'publish of {self._what} took {seconds * 1e3:.0f} ms: the serial '
                    f'session stood meanwhile')
