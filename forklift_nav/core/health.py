"""Health bookkeeping shared by the nodes: fault episodes, event rates and diagnostic reports.

Plain Python, no ROS: a node turns these into log lines and `/diagnostics` entries
(`forklift_nav.ros.diagnostics`).
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
import time
from typing import Literal

OK, WARN, ERROR, STALE = 0, 1, 2, 3   # diagnostic_msgs/DiagnosticStatus levels

LogLevel = Literal['error', 'warn', 'info']
LogLine = Callable[[LogLevel, str], None]   # a session's log lines, once per event


@dataclass
class HealthReport:
    """One diagnostic task's result: level (OK/WARN/ERROR/STALE), a message and key values."""

    name: str
    level: int
    message: str
    hardware_id: str = ''
    values: dict[str, object] = field(default_factory=dict)


@dataclass
class FaultLog:
    """Counts faults by kind and says when an episode starts or ends, so a node logs once.

    A fault kind (``'timeout'``, ``'bcc'``, ``'port'``...) is *active* from its first `record`
    until `clear`; only the transitions are worth a log line, every occurrence is counted.
    """

    counts: dict[str, int] = field(default_factory=dict)
    active: dict[str, str] = field(default_factory=dict)

    def record(self, kind: str, message: str) -> bool:
        """Count one fault; return True when it starts a new episode of that kind."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        is_new = kind not in self.active
        self.active[kind] = message
        return is_new

    def clear(self, kind: str) -> bool:
        """End an episode; return True when one was active."""
        return self.active.pop(kind, None) is not None

    def count(self, kind: str) -> int:
        """How many faults of a kind were recorded since start."""
        return self.counts.get(kind, 0)


class RateMeter:
    """Event rate over a sliding time window (like diagnostic_updater's FrequencyStatus)."""

    def __init__(self, window: float = 2.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.window = window
        self._clock = clock
        self._stamps: deque[float] = deque()
        self.total = 0

    def tick(self) -> None:
        """Record one event now."""
        self._stamps.append(self._clock())
        self.total += 1

    def rate(self) -> float:
        """Events per second over the window (0.0 with fewer than two events)."""
        now = self._clock()
        while self._stamps and now - self._stamps[0] > self.window:
            self._stamps.popleft()
        if len(self._stamps) < 2:
            return 0.0
        span = max(now - self._stamps[0], self._stamps[-1] - self._stamps[0])
        return (len(self._stamps) - 1) / span if span > 0.0 else 0.0
