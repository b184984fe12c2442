"""`SerialLink` through a real pseudo-terminal: I/O, vanishing, re-opening, locks, parity.

The exclusive lock and the parity check are tested as far as a pty allows (the termios flags
on the real fd, marked bytes). The device side is a `PtyDevice` behind a symlink, as the
emulators use it; the link's clock is moved by hand so that the back-off is checked exactly,
without sleeping.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
import itertools
import os
from pathlib import Path
import termios
import time

from manual_clock import ManualClock
import pytest
from waiting import wait_until

from forklift_nav.ports.parity_marks import ParityMarkDecoder
from forklift_nav.ports.pty_device import PtyDevice
from forklift_nav.ports.serial_link import PARITY_NONE, PARITY_PTY, SerialLink

BACKOFF, BACKOFF_MAX = 0.25, 4.0


@pytest.fixture
def device(tmp_path: Path) -> Iterator[PtyDevice]:
    with PtyDevice(str(tmp_path / 'ttyNAV')) as pty:
        yield pty


@pytest.fixture
def clock() -> ManualClock:
    return ManualClock()


@pytest.fixture
def link(device: PtyDevice, clock: ManualClock) -> Iterator[SerialLink]:
    port = SerialLink(device.path, 19200, 'even', backoff_initial=BACKOFF,
                      backoff_max=BACKOFF_MAX, clock=clock)
    yield port
    port.close()


def receive(link: SerialLink, size: int,
            until: Callable[[], bool] | None = None) -> bytes:
    """What the link reads until `size` bytes arrived, or `until()` holds; fails after 2 s."""
    data = bytearray()

    def read() -> None:
        if link.wait_readable(0.1):
            data.extend(link.read_available())
    wait_until(lambda: len(data) >= size or (until is not None and until()),
               f'{size} bytes' if until is None else 'the end of the reading', 2.0, read,
               lambda: repr(bytes(data)))
    return bytes(data)


def test_bytes_go_both_ways_and_are_counted(link: SerialLink, device: PtyDevice) -> None:
    assert link.ensure_open() and link.is_open and link.opens == 1
    assert link.write(b'sNPA\x00\x0b')
    assert device.read(2.0) == b'sNPA\x00\x0b'
    assert device.write(b'reply bytes')
    assert receive(link, 11) == b'reply bytes'
    assert (link.bytes_tx, link.bytes_rx) == (6, 11)
    assert link.read_available() == b''                            # nothing waiting
    assert link.faults.counts == {} and link.last_error == ''


def test_a_wait_ends_at_its_timeout_or_at_once_on_the_wake_fd(link: SerialLink) -> None:
    link.ensure_open()
    start = time.monotonic()
    assert not link.wait_readable(0.2)
    assert time.monotonic() - start >= 0.19
    wake_read, wake_write = os.pipe()
    try:
        os.write(wake_write, b'!')
        start = time.monotonic()
        assert not link.wait_readable(5.0, wake_fd=wake_read)     # woken, nothing to read
        assert time.monotonic() - start < 1.0
    finally:
        os.close(wake_read)
        os.close(wake_write)


def test_a_closed_link_neither_reads_nor_writes_and_a_wait_keeps_its_pace(
        link: SerialLink) -> None:
    assert not link.is_open
    assert link.read_available() == b'' and not link.write(b'x')
    start = time.monotonic()
    assert not link.wait_readable(0.2)                             # sleeps, like a port
    assert time.monotonic() - start >= 0.19
    assert link.bytes_tx == 0 and link.faults.counts == {}


def test_a_missing_port_is_retried_with_a_doubling_back_off(
        tmp_path: Path, clock: ManualClock) -> None:
    link = SerialLink(str(tmp_path / 'absent'), 19200, backoff_initial=BACKOFF,
                      backoff_max=BACKOFF_MAX, clock=clock)
    attempts = []
    for _ in range(round(16.0 / 0.125)):                           # steps exact in binary
        count = link.faults.count('port')
        assert not link.ensure_open()
        if link.faults.count('port') > count:
            attempts.append(clock.now)
        clock.advance(0.125)
    gaps = [b - a for a, b in itertools.pairwise(attempts)]
    assert gaps == pytest.approx([0.25, 0.5, 1.0, 2.0, 4.0, 4.0, 4.0])
    assert 'cannot open' in link.last_error and 'absent' in link.last_error
    assert link.faults.active.keys() == {'port'} and link.opens == 0


def test_a_vanished_port_is_reopened_after_the_back_off(
        link: SerialLink, device: PtyDevice, clock: ManualClock) -> None:
    assert link.ensure_open()
    device.unplug()                                                # the adapter is pulled
    assert receive(link, 1, until=lambda: not link.is_open) == b''   # a read finds it gone
    assert not link.is_open
    assert 'failed' in link.faults.active['port'] and link.faults.count('port') == 1
    assert not link.ensure_open() and link.faults.count('port') == 1   # waits its back-off
    clock.advance(BACKOFF)
    assert not link.ensure_open() and link.faults.count('port') == 2   # still gone
    clock.advance(BACKOFF)
    assert not link.ensure_open() and link.faults.count('port') == 3
    device.replug()                                              # plugged back in
    clock.advance(BACKOFF)
    assert not link.ensure_open()                                  # the back-off has doubled
    assert link.faults.count('port') == 3
    clock.advance(BACKOFF)
    assert link.ensure_open() and link.opens == 2
    assert 'port' not in link.faults.active and link.faults.count('port') == 3
    assert link.write(b'again') and device.read(2.0) == b'again'
    assert device.write(b'back') and receive(link, 4) == b'back'


def test_a_write_to_a_vanished_port_fails_and_closes_it(
        link: SerialLink, device: PtyDevice, clock: ManualClock) -> None:
    assert link.ensure_open()
    device.unplug()
    assert not link.write(b'lost')
    assert not link.is_open and 'write' in link.last_error
    assert link.bytes_tx == 0                                      # nothing got through
    device.replug()
    clock.advance(BACKOFF)
    assert link.ensure_open() and link.write(b'sent') and link.bytes_tx == 4


def test_the_back_off_starts_afresh_once_the_port_opens(
        link: SerialLink, device: PtyDevice, clock: ManualClock) -> None:
    assert link.ensure_open()
    device.unplug()
    link.write(b'lost')
    for _ in range(4):                                             # failed opens: 0.25 .. 2 s
        clock.advance(BACKOFF_MAX)
        assert not link.ensure_open()
    device.replug()
    clock.advance(BACKOFF_MAX)
    assert link.ensure_open()
    device.unplug()
    link.write(b'lost again')
    device.replug()
    clock.advance(BACKOFF)
    assert link.ensure_open() and link.opens == 3


def test_an_unknown_parity_is_refused(device: PtyDevice) -> None:
    with pytest.raises(ValueError, match='parity'):
        SerialLink(device.path, 19200, 'mark')


# ---------------------------------------------------------------------------------------------
# Exclusive opening and the parity check

def test_a_second_open_of_an_open_port_fails_with_one_clear_error(
        link: SerialLink, device: PtyDevice, clock: ManualClock) -> None:
    assert link.ensure_open()
    thief = SerialLink(device.path, 19200, 'even', clock=clock)
    assert not thief.ensure_open()
    assert thief.last_error == (f'cannot open {device.path}: in use by another process '
                                '(held exclusively)')
    assert thief.faults.counts == {'port': 1}
    # The lock goes with the holder (and with a killed process): then the port opens.
    link.close()
    clock.advance(BACKOFF)
    assert thief.ensure_open()
    thief.close()


def test_the_same_pty_reopens_at_once(link: SerialLink, clock: ManualClock) -> None:
    # Opening a pty with PARENB again failed with EINVAL (a pty drops the bit); a pty is
    # opened without parity, and says so.
    for _ in range(3):
        assert link.ensure_open(), link.last_error
        assert link.parity_check == PARITY_PTY
        link.close()


def test_parity_errors_are_checked_and_marked_on_the_real_fd(
        link: SerialLink, device: PtyDevice) -> None:
    assert link.ensure_open()
    fd = os.open(device.path, os.O_RDWR | os.O_NOCTTY)   # termios are the tty's, not the fd's
    try:
        iflag = termios.tcgetattr(fd)[0]
    finally:
        os.close(fd)
    assert iflag & termios.INPCK and iflag & termios.PARMRK
    assert not iflag & (termios.IGNPAR | termios.ISTRIP)
    # With PARMRK the line discipline doubles a real 0xFF; the link undoes it.
    assert device.write(b'\x02\xff\x11\xff')
    assert receive(link, 4) == b'\x02\xff\x11\xff' and link.line_errors == 0
    assert link.bytes_rx == 6


def test_marked_bytes_are_dropped_and_counted(link: SerialLink, device: PtyDevice) -> None:
    # A pty cannot make a parity error. With PARMRK cleared on it, the line discipline
    # passes bytes as written, so the device can write the marks a real UART's driver
    # would deliver: FF 00 x for a byte x received with a parity error.
    assert link.ensure_open()
    fd = os.open(device.path, os.O_RDWR | os.O_NOCTTY)
    try:
        attrs = termios.tcgetattr(fd)
        attrs[0] &= ~termios.PARMRK
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
    finally:
        os.close(fd)
    assert device.write(b'\x02\x11\xff\x00\x50\x50\xff\xff')
    assert receive(link, 4) == b'\x02\x11\x50\xff' and link.line_errors == 1


def test_without_parity_nothing_is_marked(device: PtyDevice, clock: ManualClock) -> None:
    link = SerialLink(device.path, 115200, 'none', clock=clock)
    assert link.ensure_open() and link.parity_check == PARITY_NONE
    assert device.write(b'\xff\x00\x01')
    assert receive(link, 3) == b'\xff\x00\x01' and link.line_errors == 0
    link.close()


@pytest.mark.parametrize(('raw', 'data', 'errors'), [
    ([b'\x01\x02'], b'\x01\x02', 0),
    ([b'\xff\xff'], b'\xff', 0),                        # a real 0xFF
    ([b'\x01\xff\x00\x41\x02'], b'\x01\x02', 1),        # 0x41 arrived with a parity error
    ([b'\xff\x00\x00'], b'', 1),                        # a break
    ([b'\x01\xff', b'\xff\x02'], b'\x01\xff\x02', 0),   # escapes cut between two reads
    ([b'\xff', b'\x00', b'\x41\x05'], b'\x05', 1),
    ([b'\xff\x00\x41\xff\x00\x42\xff\xff'], b'\xff', 2),
])
def test_the_parity_mark_decoder(raw: list[bytes], data: bytes, errors: int) -> None:
    decoder = ParityMarkDecoder()
    assert b''.join(decoder.feed(chunk) for chunk in raw) == data
    assert decoder.errors == errors
