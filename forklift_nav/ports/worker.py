"""`Worker`: the one thread that owns a serial port, with a stop flag and a wake-up descriptor.

A device session runs its loop in a `Worker` so that serial I/O never runs on a ROS executor;
so does a device emulator (`nav200.emulator`, `plc.emulator`), on its pty. The loop sleeps
with `wait` (a timeout, or until stopped) or blocks in `select` on the port and `wake_fd`
together, so that `wake()` from another thread (a new set point, a stop) ends the wait at once.
`call` runs an action in the thread between two such waits, for what must not happen under
its `select`, e.g. closing the descriptor it waits on.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable
import contextlib
import os
import threading


class _Call:
    """An action queued by `Worker.call`; its exception goes back to the caller."""

    def __init__(self, action: Callable[[], None]) -> None:
        self.action = action
        self.done = threading.Event()
        self.error: Exception | None = None


class Worker:
    """Runs `target()` once in a daemon thread; `target` loops until `stopping` is set."""

    def __init__(self, target: Callable[[], None], name: str) -> None:
        self._target = target
        self._name = name
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._calls: deque[_Call] = deque()
        self._calls_lock = threading.Lock()
        self._ended = False  # under `_calls_lock`: the target returned, `call` runs here
        self._wake_r, self._wake_w = os.pipe()
        self._pipe_lock = threading.Lock()
        self._pipe_open = True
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
            self._thread = threading.Thread(target=self._main, name=self._name, daemon=True)
            self._thread.start()

    def call(self, action: Callable[[], None], timeout: float = 5.0) -> bool:
        """Run `action` in the thread and wait for it; False if it has not run in `timeout` s.

        The loop runs it at its next `run_calls`, and a `wake()` ends a `select` on `wake_fd`
        for that; after a timeout it still runs then. What the action raises is raised here.
        Before `start`, once the target has returned, and from the thread itself the action
        runs in the caller at once.
        """
        call = _Call(action)
        with self._calls_lock:
            queued = (self._thread is not None and not self._ended
                      and self._thread is not threading.current_thread())
            if queued:
                self._calls.append(call)
        if not queued:
            action()
            return True
        self.wake()
        if not call.done.wait(timeout):
            return False
        if call.error is not None:
            raise call.error
        return True

    def run_calls(self) -> None:
        """Run the actions queued by `call`, in order (in the thread, between two waits)."""
        while self._calls:
            call = self._calls.popleft()
            try:
                call.action()
            except Exception as exc:  # the caller's error, not the loop's
                call.error = exc
            finally:
                call.done.set()

    def wait(self, seconds: float) -> bool:
        """Sleep up to `seconds`; True if stopped meanwhile (or before)."""
        return self._stop.wait(seconds)

    def wake(self) -> None:
        """End a `select` on `wake_fd` now (from any thread); nothing once stopped."""
        with self._pipe_lock:
            if self._pipe_open:   # a closed pipe's number may belong to another file by now
                with contextlib.suppress(BlockingIOError, OSError):  # one is already pending
                    os.write(self._wake_w, b'\0')

    def drain(self) -> None:
        """Consume pending wake-ups (in the worker, after its `select` returned)."""
        with contextlib.suppress(BlockingIOError, OSError):
            os.read(self._wake_r, 64)

    def stop(self, timeout: float = 5.0) -> None:
        """Set `stopping`, wake the thread and wait for it to end, then release the pipe.

        A thread that has not ended within `timeout` keeps the pipe (two descriptors).
        """
        if self._stop.is_set():
            return
        self._stop.set()
        self.wake()
        if self._thread is not None:
            self._thread.join(timeout=timeout)
            if self._thread.is_alive():
                return    # stuck in I/O: it keeps its pipe, which it may still select on
        with self._pipe_lock:
            self._pipe_open = False
            os.close(self._wake_r)
            os.close(self._wake_w)

    def _main(self) -> None:
        try:
            self._target()
        finally:
            # Calls queued while the target ended still run; later ones run in their caller.
            with self._calls_lock:
                self._ended = True
            self.run_calls()
