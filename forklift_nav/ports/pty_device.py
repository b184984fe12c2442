"""The device side of a pseudo-terminal, for emulators that stand in for real serial devices.

A `PtyDevice` holds the master end; drivers open the slave end (or a stable symlink to it)
exactly as they would open `/dev/ttyUSB0`. `unplug()` and `replug()` play a USB adapter
being pulled and plugged back in. A `PtyServer` is an emulator's frame: its `PtyDevice`
served by one `ports.worker.Worker` thread, with the start/stop of both.
"""
from __future__ import annotations

import os
import select
import termios
import time
import tty
from typing import Self

from forklift_nav.ports.worker import Worker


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

    def read(self, timeout: float, wake_fd: int | None = None) -> bytes:
        """Bytes the driver wrote, waiting up to `timeout` s for the first (b'' if none).

        While unplugged the call just waits, so that a loop keeps its pace. `wake_fd` (a
        `ports.worker.Worker.wake_fd`) ends the wait early when it turns readable; the caller
        drains it.
        """
        master = self._master
        fds = ([] if master is None else [master]) + ([] if wake_fd is None else [wake_fd])
        readable, _, _ = select.select(fds, [], [], timeout)
        if master is None or master not in readable:
            return b''
        try:
            return os.read(master, 4096)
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


class PtyServer:
    """A `PtyDevice` (`_device`) served by `_serve` in a `Worker` thread (`_worker`).

    `_serve` loops until `_worker.stopping`: it runs `_worker.run_calls()`, reads with
    `_device.read(timeout, _worker.wake_fd)` and drains the wake-up. The thread owns the pty's
    descriptors, so unplugging goes through `_worker.call` (closing them under its `select`
    would race).
    """

    def __init__(self, link_path: str | None, name: str) -> None:
        self._device = PtyDevice(link_path)
        self._worker = Worker(self._serve, name)

    @property
    def path(self) -> str:
        """The port a driver opens (the symlink if one was asked for)."""
        return self._device.path

    @property
    def pty_name(self) -> str:
        """The pty's own name (/dev/pts/N), where the symlink points."""
        return self._device.slave_name

    @property
    def is_present(self) -> bool:
        """False while unplugged."""
        return self._device.is_present

    def start(self) -> Self:
        """Start serving in the background thread."""
        if self._worker.stopping:
            raise RuntimeError('a stopped emulator cannot be restarted')
        self._worker.start()
        return self

    def stop(self) -> None:
        """Stop serving and release the pty and the symlink (for good)."""
        self._worker.stop()
        self._device.close()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _serve(self) -> None:
        raise NotImplementedError
