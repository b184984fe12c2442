"""At most one log line per period for a message that can come in floods (goals, refusals).

rclpy's `throttle_duration_sec` drops the lines in between without a trace; this throttle
keeps count, so the next line says how many were held back (the counts are also in the
controller's status). A flood of 1000 goals/s then writes one line a second, not 1 MB per 10 s.
No rclpy import: the node passes the text on to its logger.
"""
from __future__ import annotations

from collections.abc import Callable
import math
import time

__all__ = ['LogThrottle']


class LogThrottle:
    """Let a line through when `period` seconds have passed since the last one let through."""

    def __init__(self, period: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.period = period
        self._clock = clock
        self._last = -math.inf
        self._held = 0

    def __call__(self, text: str) -> str | None:
        """`text` to log now (with the count held back since the last line), or None."""
        now = self._clock()
        if now - self._last < self.period:
            self._held += 1
            return None
        held, self._last, self._held = self._held, now, 0
        return text if not held else f'{text} (and {held} more in the last {self.period:g} s)'
