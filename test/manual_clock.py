"""Clocks a test moves by hand, for code that takes `clock=time.monotonic`."""
from __future__ import annotations

import threading


class ManualClock:
    """Stands still until the test advances it."""

    def __init__(self, now: float = 100.0) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


class WorkerClock(ManualClock):
    """A `ManualClock` shared with a session's worker thread, which counts its reads.

    A test waits (`wait_reads`) until the worker has looked at the time it set. `thread`
    names the worker's thread; None counts every thread but the main one.
    """

    def __init__(self, thread: str | None = None, timeout: float = 10.0) -> None:
        super().__init__()
        self.worker_reads = 0
        self._thread = thread
        self._timeout = timeout
        self._changed = threading.Condition()

    def __call__(self) -> float:
        with self._changed:
            current = threading.current_thread()
            if (current.name == self._thread if self._thread is not None
                    else current is not threading.main_thread()):
                self.worker_reads += 1
                self._changed.notify_all()
            return super().__call__()

    def advance(self, seconds: float) -> None:
        with self._changed:
            super().advance(seconds)

    def wait_reads(self, count: int) -> None:
        """Wait until the worker has read the clock `count` more times."""
        with self._changed:
            target = self.worker_reads + count
            if not self._changed.wait_for(lambda: self.worker_reads >= target, self._timeout):
                raise AssertionError(f'timed out waiting for {count} looks at the clock')
