"""`Worker`: the one thread that owns a serial port, with a stop flag and a wake-up descriptor.

A device session runs its loop in a `Worker` so that serial I/O never runs on a ROS executor.
The loop sleeps with `wait` (a timeout, or until stopped) or blocks in `select` on the port
and `wake_fd` together, so that `wake()` from another thread (a new set point, a stop) ends
the wait at once.
"""
from __future__ import annotations

from collections.abc import Callable
import contextlib
import os
import threading


class Worker:
    """Runs `target()` once in a daemon thread; `target` loops until `stopping` is set."""

    def __init__(self, target: Callable[[], None], name: str) -> None:
        self._target = target
        self._name = name
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)

    @property
    def stopping(self) -> bool:
        """True once `stop` was called."""
        return self._stop.is_set()

    @property
    def wake_fd(self) -> int:
        """A descriptor that turns readable on `wake()` or `stop()`; for `select`."""
        return self._wake_r

    def start(self) -> None:
        """Start the thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._target, name=self._name, daemon=True)
            self._thread.start()

    def wait(self, seconds: float) -> bool:
        """Sleep up to `seconds`; True if stopped meanwhile (or before)."""
        return self._stop.wait(seconds)

    def wake(self) -> None:
        """End a `select` on `wake_fd` now (from any thread)."""
        with contextlib.suppress(BlockingIOError, OSError):    # a wake-up is already pending
            os.write(self._wake_w, b'\0')

    def drain(self) -> None:
        """Consume pending wake-ups (in the worker, after its `select` returned)."""
        with contextlib.suppress(BlockingIOError, OSError):
            os.read(self._wake_r, 64)

    def stop(self, timeout: float = 5.0) -> None:
        """Set `stopping`, wake the thread and wait for it to end, then release the pipe."""
        if self._stop.is_set():
            return
        self._stop.set()
        self.wake()
        if self._thread is not None:
            self._thread.join(timeout=timeout)
        os.close(self._wake_r)
        os.close(self._wake_w)
