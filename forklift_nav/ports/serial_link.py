"""A serial port that survives being unplugged: non-blocking I/O and re-opening with back-off.

Used by the NAV200 driver and the PLC bridge. No ROS here: faults are reported through a
`FaultLog` and the caller decides what to log and publish.
"""
from __future__ import annotations

from collections.abc import Callable
import contextlib
import select
import termios
import time

import serial

from forklift_nav.core.health import FaultLog

PARITIES = {'none': serial.PARITY_NONE, 'even': serial.PARITY_EVEN, 'odd': serial.PARITY_ODD}
# pyserial lets termios.error (tcsetattr on open, tcdrain in flush) through; it is no OSError.
_IO_ERRORS = (serial.SerialException, OSError, termios.error)


class SerialLink:
    """Owns one serial port; every I/O error closes it and the next `ensure_open` retries.

    The retry delay doubles from `backoff_initial` up to `backoff_max` while opening fails, and
    resets once the port opens. Fault kinds recorded: ``'port'`` (cannot open, or vanished).
    """

    def __init__(self, port: str, baudrate: int, parity: str = 'none', *,
                 faults: FaultLog | None = None, backoff_initial: float = 0.25,
                 backoff_max: float = 4.0, clock: Callable[[], float] = time.monotonic) -> None:
        if parity not in PARITIES:
            raise ValueError(f'parity must be one of {sorted(PARITIES)}, not {parity!r}')
        self.port = port
        self.baudrate = baudrate
        self.parity = parity
        self.faults = faults if faults is not None else FaultLog()
        self.backoff_initial = backoff_initial
        self.backoff_max = backoff_max
        self._clock = clock
        self._serial: serial.Serial | None = None
        self._backoff = backoff_initial
        self._next_attempt = 0.0
        self.opens = 0
        self.bytes_rx = 0
        self.bytes_tx = 0
        self.last_error = ''

    @property
    def is_open(self) -> bool:
        """True while the port is open."""
        return self._serial is not None

    def ensure_open(self) -> bool:
        """Open the port if it is closed and the back-off has elapsed; return `is_open`."""
        if self._serial is not None:
            return True
        now = self._clock()
        if now < self._next_attempt:
            return False
        try:
            port = serial.Serial(self.port, self.baudrate, bytesize=serial.EIGHTBITS,
                                 parity=PARITIES[self.parity], stopbits=serial.STOPBITS_ONE,
                                 timeout=0, write_timeout=0.5)
            port.reset_input_buffer()
        except (*_IO_ERRORS, ValueError) as exc:
            self._fail(f'cannot open {self.port}: {exc}')
            self._next_attempt = now + self._backoff
            self._backoff = min(2.0 * self._backoff, self.backoff_max)
            return False
        self._serial = port
        self._backoff = self.backoff_initial
        self.opens += 1
        self.faults.clear('port')
        return True

    def read_available(self) -> bytes:
        """Return whatever bytes are waiting (possibly none) without blocking."""
        if self._serial is None:
            return b''
        try:
            data = self._serial.read(max(1, self._serial.in_waiting))
        except _IO_ERRORS as exc:
            self._lost(f'read from {self.port} failed: {exc}')
            return b''
        self.bytes_rx += len(data)
        return data

    def wait_readable(self, timeout: float, wake_fd: int | None = None) -> bool:
        """Block up to `timeout` seconds until the port is readable; return True if it is.

        A vanished port also reads as readable: the following `read_available` then fails and
        closes it. With the port closed this just sleeps, so a caller's loop keeps its pace.
        `wake_fd` (e.g. the read end of a pipe) ends the wait early when it becomes readable;
        the caller drains it.
        """
        extra = [] if wake_fd is None else [wake_fd]
        if self._serial is None:
            if extra:
                select.select(extra, [], [], timeout)
            else:
                time.sleep(timeout)
            return False
        try:
            fd = self._serial.fileno()
            readable, _, _ = select.select([fd, *extra], [], [], timeout)
        except (OSError, ValueError) as exc:
            self._lost(f'{self.port} vanished: {exc}')
            return False
        return fd in readable

    def write(self, data: bytes) -> bool:
        """Write all of `data`; return False (and close the port) on failure."""
        if self._serial is None:
            return False
        try:
            self._serial.write(data)
            self._serial.flush()
        except _IO_ERRORS as exc:
            self._lost(f'write to {self.port} failed: {exc}')
            return False
        self.bytes_tx += len(data)
        return True

    def close(self) -> None:
        """Close the port (the next `ensure_open` may re-open it at once)."""
        if self._serial is not None:
            with contextlib.suppress(*_IO_ERRORS):
                self._serial.close()
            self._serial = None

    def _lost(self, message: str) -> None:
        self.close()
        self._fail(message)
        self._next_attempt = self._clock() + self._backoff

    def _fail(self, message: str) -> None:
        self.last_error = message
        self.faults.record('port', message)
