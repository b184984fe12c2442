"""`SerialLink` through a real pseudo-terminal: I/O, a port that vanishes, and re-opening.

The device side is a `PtyDevice` behind a symlink, as the emulators use it; the link's clock is
moved by hand so that the back-off is checked exactly, without sleeping.
"""
from __future__ import annotations

from collections.abc import Iterator
import itertools
import os
from pathlib import Path
import time

from manual_clock import ManualClock
import pytest

from forklift_nav.ports.pty_device import PtyDevice
from forklift_nav.ports.serial_link import SerialLink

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


def receive(link: SerialLink, size: int, timeout: float = 2.0) -> bytes:
    """What the link reads until `size` bytes arrived (or `timeout` passed)."""
    data = b''
    deadline = time.monotonic() + timeout
    while len(data) < size and time.monotonic() < deadline:
        if link.wait_readable(0.1):
            data += link.read_available()
    return data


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
    device.vanish()                                                # the adapter is pulled
    assert receive(link, 1, timeout=0.5) == b''
    assert not link.is_open
    assert 'failed' in link.faults.active['port'] and link.faults.count('port') == 1
    assert not link.ensure_open() and link.faults.count('port') == 1   # waits its back-off
    clock.advance(BACKOFF)
    assert not link.ensure_open() and link.faults.count('port') == 2   # still gone
    clock.advance(BACKOFF)
    assert not link.ensure_open() and link.faults.count('port') == 3
    device.reappear()                                              # plugged back in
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
    device.vanish()
    assert not link.write(b'lost')
    assert not link.is_open and 'write' in link.last_error
    assert link.bytes_tx == 0                                      # nothing got through
    device.reappear()
    clock.advance(BACKOFF)
    assert link.ensure_open() and link.write(b'sent') and link.bytes_tx == 4


def test_the_back_off_starts_afresh_once_the_port_opens(
        link: SerialLink, device: PtyDevice, clock: ManualClock) -> None:
    assert link.ensure_open()
    device.vanish()
    link.write(b'lost')
    for _ in range(4):                                             # failed opens: 0.25 .. 2 s
        clock.advance(BACKOFF_MAX)
        assert not link.ensure_open()
    device.reappear()
    clock.advance(BACKOFF_MAX)
    assert link.ensure_open()
    device.vanish()
    link.write(b'lost again')
    device.reappear()
    clock.advance(BACKOFF)
    assert link.ensure_open() and link.opens == 3


def test_an_unknown_parity_is_refused(device: PtyDevice) -> None:
    with pytest.raises(ValueError, match='parity'):
        SerialLink(device.path, 19200, 'mark')
