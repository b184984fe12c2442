"""The device side of a pseudo-terminal, for emulators that stand in for real serial devices.

A `PtyDevice` holds the master end; drivers open the slave end (or a stable symlink to it)
exactly as they would open `/dev/ttyUSB0`. `unplug()` and `replug()` play a USB adapter
being pulled and plugged back in.
"""
from __future__ import annotations

import os
import select
import termios
import time
import tty


class PtyDevice:
    """One pseudo-terminal; `path` is what a driver opens."""

    def __init__(self, link_path: str | None = None) -> None:
        self.link_path = link_path
        self._master: int | None = None
        self._slave: int | None = None
        self.slave_name = ''
        self.open()

    @property
    def path(self) -> str:
        """The port name a driver should open: the symlink if one was asked for."""
        return self.link_path or self.slave_name

    @property
    def is_present(self) -> bool:
        """False between `unplug()` and `replug()`."""
        return self._master is not None

    def open(self) -> None:
        """Create the pty (raw mode, like a serial line) and point the symlink at it."""
        master, slave = os.openpty()
        tty.setraw(slave, termios.TCSANOW)
        # The device keeps its own slave fd open so that the master never reads EIO while no
        # driver is connected; it never reads from it.
        self._master, self._slave = master, slave
        self.slave_name = os.ttyname(slave)
        os.set_blocking(master, False)
        if self.link_path:
            tmp = f'{self.link_path}.tmp{os.getpid()}'
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.slave_name, tmp)
            os.replace(tmp, self.link_path)

    def read(self, timeout: float) -> bytes:
        """Bytes the driver wrote, waiting up to `timeout` s for the first (b'' if none)."""
        if self._master is None:
            return b''
        readable, _, _ = select.select([self._master], [], [], timeout)
        if not readable:
            return b''
        try:
            return os.read(self._master, 4096)
        except (BlockingIOError, OSError):
            return b''

    def write(self, data: bytes, timeout: float | None = None) -> bool:
        """Send bytes to the driver (dropped while the device has vanished); True if all went.

        The pty buffers about 18 kB that nobody reads. With `timeout`, the rest is dropped
        once the buffer has stayed full that long, as a UART sends into the void when no one
        listens; without it, the call waits for a reader.
        """
        if self._master is None:
            return False
        view = memoryview(data)
        deadline = None if timeout is None else time.monotonic() + timeout
        while view:
            try:
                written = os.write(self._master, view)
            except BlockingIOError:
                wait = 0.05 if deadline is None else min(0.05, deadline - time.monotonic())
                if wait <= 0.0:
                    return False
                select.select([], [self._master], [], wait)
                continue
            except OSError:
                return False
            view = view[written:]
        return True

    def unplug(self) -> None:
        """Unplug: close the pty (the driver's reads fail) and remove the symlink."""
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = None
        if self.link_path and os.path.lexists(self.link_path):
            os.unlink(self.link_path)

    def replug(self) -> None:
        """Plug back in: a new pty behind the same symlink."""
        if self._master is None:
            self.open()

    def close(self) -> None:
        """Release the pty and the symlink for good."""
        self.unplug()

    def __enter__(self) -> PtyDevice:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
