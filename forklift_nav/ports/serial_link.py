"""A serial port that survives being unplugged: non-blocking I/O and re-opening with back-off.

Used by the NAV200 driver and the PLC bridge. No ROS here: faults are reported through a
`FaultLog` and the caller decides what to log and publish.

The port is opened exclusively: pyserial's `exclusive=True` (an flock the kernel drops when the
process dies, so a restarted driver gets the port back) and, on a real serial device, TIOCEXCL
as well, so that no second program can steal the line. With a parity, received parity is
checked (pyserial clears INPCK; it is set here, with PARMRK so that errored bytes are marked
and dropped by `ParityMarkDecoder`). A pseudo-terminal carries no parity bit at all: there the
port is opened without one and `parity_check` says so.
"""
from __future__ import annotations

from collections.abc import Callable
import contextlib
import errno
import fcntl
import os
import select
import termios
import time

import serial

from forklift_nav.core.health import FaultLog
from forklift_nav.ports.parity_marks import ParityMarkDecoder

PARITIES = {'none': serial.PARITY_NONE, 'even': serial.PARITY_EVEN, 'odd': serial.PARITY_ODD}
# pyserial lets termios.error (tcsetattr on open, tcdrain in flush) through; it is no OSError.
_IO_ERRORS = (serial.SerialException, OSError, termios.error)
# Linux device majors of Unix98 pty slaves (Documentation/admin-guide/devices.txt).
_PTY_MAJORS = range(136, 144)

PARITY_CHECKED = 'on (INPCK, PARMRK)'
PARITY_NONE = 'off (parity none)'
PARITY_PTY = 'not possible: a pseudo-terminal carries no parity bit'


def is_pseudo_terminal(path: str) -> bool:
    """True if `path` (a symlink is followed) is a pty slave, as an emulator's port is."""
    try:
        return os.major(os.stat(path).st_rdev) in _PTY_MAJORS
    except OSError:
        return False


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
        self._marks: ParityMarkDecoder | None = None
        self.parity_check = ''  # how received parity is checked, set on each opening
        self.line_errors = 0  # bytes received with a parity/framing error (or a break)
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
        # A pty drops PARENB, and re-opening one with it fails (EINVAL: the only change asked
        # for is refused), so an emulator's port is opened without parity.
        pty = is_pseudo_terminal(self.port)
        parity = 'none' if pty else self.parity
        try:
            port = serial.Serial(self.port, self.baudrate, bytesize=serial.EIGHTBITS,
                                 parity=PARITIES[parity], stopbits=serial.STOPBITS_ONE,
                                 timeout=0, write_timeout=0.5, exclusive=True)
        except serial.SerialException as exc:
            busy = exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EBUSY)
            reason = 'in use by another process (held exclusively)' if busy else exc
            return self._open_failed(now, f'cannot open {self.port}: {reason}')
        except (*_IO_ERRORS, ValueError) as exc:
            return self._open_failed(now, f'cannot open {self.port}: {exc}')
        try:
            if not pty:
                fcntl.ioctl(port.fileno(), termios.TIOCEXCL)
            marking = self.parity != 'none'
            if marking:
                self._mark_parity_errors(port.fileno())
            port.reset_input_buffer()
        except _IO_ERRORS as exc:
            with contextlib.suppress(*_IO_ERRORS):
                port.close()
            return self._open_failed(now, f'cannot set up {self.port}: {exc}')
        self.parity_check = (PARITY_NONE if not marking else PARITY_PTY if pty
                             else PARITY_CHECKED)
        self._marks = ParityMarkDecoder() if marking else None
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
        if self._marks is None:
            return data
        before = self._marks.errors
        data = self._marks.feed(data)
        self.line_errors += self._marks.errors - before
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
                fcntl.ioctl(self._serial.fileno(), termios.TIOCNXCL)
            with contextlib.suppress(*_IO_ERRORS):
                self._serial.close()
            self._serial = None
            self._marks = None

    @staticmethod
    def _mark_parity_errors(fd: int) -> None:
        """Check received parity and mark errored bytes (FF 00 x); a real FF comes as FF FF."""
        attrs = termios.tcgetattr(fd)
        attrs[0] = (attrs[0] | termios.INPCK | termios.PARMRK) & ~(termios.IGNPAR
                                                                   | termios.ISTRIP)
        termios.tcsetattr(fd, termios.TCSANOW, attrs)

    def _open_failed(self, now: float, message: str) -> bool:
        self._fail(message)
        self._next_attempt = now + self._backoff
        self._backoff = min(2.0 * self._backoff, self.backoff_max)
        return False

    def _lost(self, message: str) -> None:
        self.close()
        self._fail(message)
        self._next_attempt = self._clock() + self._backoff

    def _fail(self, message: str) -> None:
        self.last_error = message
        self.faults.record('port', message)
