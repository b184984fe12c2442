"""The NAV200 emulator over a real pseudo-terminal, spoken to with pyserial like a driver would.

The emulator's delays (a slow reply, `setup_delay`, `scan_period`) are wall-clock time by
design: they are measured on it, where a test checks them.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
import math
import os
import time

from process_harness import Processes
import pytest
import serial
from waiting import wait_until

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D, wrap_angle
from forklift_nav.nav200 import CorruptFrame, StreamParser, Telegram
from forklift_nav.nav200.emulator import Nav200Emulator, SentPosition

TRUCK = (12.0, -3.5, 0.75)


class Client:
    """The host side: one pyserial port at 19200 8E1 and a stream parser."""

    def __init__(self, path: str) -> None:
        self.port = serial.Serial(path, 19200, parity=serial.PARITY_EVEN, timeout=0.05)
        self.parser = StreamParser()

    def send(self, data: bytes | Telegram) -> None:
        self.port.write(data.encode() if isinstance(data, Telegram) else data)

    def receive(self, timeout: float = 5.0) -> list[Telegram | CorruptFrame]:
        """Everything framed until the first telegram (or BCC failure) has arrived."""
        items: list[Telegram | CorruptFrame] = []

        def read() -> None:   # what is there, or the first byte to come (the port's 50 ms)
            items.extend(self.parser.feed(self.port.read(max(1, self.port.in_waiting))))

        wait_until(lambda: items, 'a reply', timeout, step=read)
        return items

    def ask(self, request: bytes | Telegram, timeout: float = 5.0) -> Telegram:
        self.send(request)
        items = self.receive(timeout)
        assert len(items) == 1 and isinstance(items[0], Telegram), items
        return items[0]


@pytest.fixture
def make(tmp_path) -> Iterator[Callable[..., tuple[Nav200Emulator, Client]]]:
    """Start an emulator (symlink in tmp_path) and open a client on it; both cleaned up."""
    made: list[tuple[Nav200Emulator, list[Client]]] = []

    def factory(pose_source=lambda: TRUCK, **kwargs) -> tuple[Nav200Emulator, Client]:
        link = str(tmp_path / f'nav200_{len(made)}')
        emulator = Nav200Emulator(pose_source, link, **kwargs).start()
        clients = [Client(emulator.path)]
        made.append((emulator, clients))
        return emulator, clients[0]

    yield factory
    for emulator, clients in made:
        for client in clients:
            client.port.close()
        emulator.stop()
        assert not os.path.lexists(emulator.path)


def _recorded(emulator: Nav200Emulator, count: int) -> list[SentPosition]:
    """The position replies, once the emulator has noted `count` (it does after sending)."""
    wait_until(lambda: len(emulator.sent_positions) >= count, f'{count} replies noted')
    return list(emulator.sent_positions)


def _positioning(client: Client) -> None:
    assert client.ask(nav200.standby()) == nav200.standby()
    assert client.ask(nav200.positioning()) == nav200.positioning()


def _error(telegram: Telegram) -> tuple[str, int, int, int]:
    error = nav200.decode_error(telegram)
    return error.function, error.error_class, error.group, error.spec


def test_modes_echoes_and_error_telegrams(make) -> None:
    emulator, client = make()
    assert emulator.mode == 'S'
    # A position request in standby is refused (positioning group, "wrong command").
    assert _error(client.ask(nav200.get_position())) == ('P', 1, 7, 3)
    assert nav200.decode_version_number(client.ask(nav200.version_number())) == (1, 3, 2)
    assert nav200.decode_version_string(client.ask(nav200.version_string())) == 'NAV200 emulator'
    assert client.ask(nav200.positioning(4)) == Telegram('P', 'A')
    assert (emulator.mode, emulator.sliding_mean) == ('P', 4)
    assert client.ask(nav200.select_layer(0)) == nav200.select_layer(0)
    assert _error(client.ask(nav200.select_layer(3))) == ('L', 1, 7, 8)
    assert client.ask(nav200.set_pose(0, 1.0, 2.0, 0.5)) == nav200.set_pose(0, 1.0, 2.0, 0.5)
    assert emulator.last_set_pose.x == pytest.approx(1.0)
    # Standby queries outside standby, unknown commands, unimplemented ones, wrong data.
    assert _error(client.ask(nav200.version_number())) == ('V', 1, 2, 3)
    assert _error(client.ask(Telegram('X', 'Y'))) == ('Y', 1, 1, 1)
    assert _error(client.ask(Telegram('M', 'S', bytes(12)))) == ('S', 1, 6, 2)
    assert _error(client.ask(Telegram('P', 'P', b'\x00'))) == ('P', 1, 7, 6)
    assert _error(client.ask(Telegram('P', 'N', b'\x00'))) == ('N', 1, 7, 6)
    # A request with a bad BCC gets a communication error.
    assert _error(client.ask(b'\x02\x05\x50\x50\x08')) == ('P', 7, 1, 11)
    assert emulator.bad_requests == 1
    # Non-strict: a direct jump between modes is accepted.
    assert client.ask(Telegram('M', 'A')) == Telegram('M', 'A')
    assert client.ask(nav200.positioning()) == nav200.positioning()
    assert emulator.requests['PA'] == 1 and emulator.requests['PN'] == 2


def test_strict_mode_needs_standby_between_modes(make) -> None:
    emulator, client = make(strict=True)
    assert client.ask(Telegram('M', 'A')) == Telegram('M', 'A')
    assert _error(client.ask(nav200.positioning())) == ('A', 1, 6, 3)
    assert emulator.mode == 'M'
    assert client.ask(nav200.standby()) == nav200.standby()
    assert client.ask(nav200.positioning()) == nav200.positioning()


def test_position_reports_the_scanner_head_through_the_mount(make) -> None:
    mount = (0.8, -0.3, 0.2)
    emulator, client = make(mount=mount, quality=88, reflectors=5)
    _positioning(client)
    position = nav200.decode_position(client.ask(nav200.get_position()))
    head = nav200.scanner_pose(Pose2D(*TRUCK), Pose2D(*mount))
    assert (position.x, position.y) == pytest.approx((head.x, head.y), abs=0.0005)
    assert wrap_angle(position.theta - (TRUCK[2] + mount[2])) == pytest.approx(0, abs=1e-4)
    assert (position.quality, position.reflectors) == (88, 5)
    sent = _recorded(emulator, 1)[-1]
    assert sent.intact and sent.truck == Pose2D(*TRUCK) and sent.request == 'PP'


def test_a_frozen_emulator_repeats_its_last_fix_bit_for_bit(make) -> None:
    truck = [TRUCK]
    emulator, client = make(pose_source=lambda: truck[0])
    _positioning(client)
    last = client.ask(nav200.get_position())
    emulator.frozen = True
    truck[0] = (TRUCK[0] + 1.0, TRUCK[1] - 0.5, TRUCK[2] + 0.3)      # the truck drives on
    for request in (nav200.get_position(), nav200.get_position_with_speed(0.5, 0.0, 0.1)):
        frozen = client.ask(request)
        assert frozen.encode() == last.encode()
    emulator.frozen = False
    moved = nav200.decode_position(client.ask(nav200.get_position()))
    assert (moved.x, moved.y) == pytest.approx(truck[0][:2], abs=0.0005)


def test_an_offset_is_added_in_the_layer_frame_to_what_it_reports(make) -> None:
    mount = (0.8, -0.3, 0.2)
    emulator, client = make(mount=mount)
    _positioning(client)
    emulator.offset.target = Pose2D(1.0, -0.25, 3.0)
    position = nav200.decode_position(client.ask(nav200.get_position()))
    head = nav200.scanner_pose(Pose2D(*TRUCK), Pose2D(*mount))
    assert (position.x, position.y) == pytest.approx((head.x + 1.0, head.y - 0.25), abs=0.0005)
    assert wrap_angle(position.theta - head.theta - 3.0) == pytest.approx(0, abs=1e-4)
    assert _recorded(emulator, 1)[-1].truck == Pose2D(*TRUCK)     # the truth is untouched
    emulator.offset.target = Pose2D(0.0, 0.0, 0.0)
    position = nav200.decode_position(client.ask(nav200.get_position()))
    assert (position.x, position.y) == pytest.approx((head.x, head.y), abs=0.0005)


def test_speed_inputs_are_decoded_and_kept(make) -> None:
    emulator, client = make()
    _positioning(client)
    for request, expected in [
            (nav200.get_position_with_speed(0.5, -0.2), (0.5, -0.2, None, False)),
            (nav200.get_position_with_speed(0.5, 0.0, 0.5), (0.5, 0.0, 0.5, False)),
            (nav200.get_position_with_speed(-1.0, 0.1, -0.3, absolute=True),
             (-1.0, 0.1, -0.3, True))]:
        assert client.ask(request).code == 'PP'
        speed = emulator.last_speed
        assert (speed.vx, speed.vy) == pytest.approx(expected[:2], abs=0.001)
        assert speed.absolute == expected[3]
        if expected[2] is None:
            assert speed.omega is None
        else:
            assert speed.omega == pytest.approx(expected[2], abs=2e-4)
    assert emulator.requests['Pv'] == emulator.requests['Pw'] == emulator.requests['PV'] == 1


def test_faults_on_position_replies(make) -> None:
    emulator, client = make()
    _positioning(client)
    pp = nav200.get_position()

    emulator.inject('garbage', count=3)
    for _ in range(3):
        client.send(pp)
        items = client.receive()
        while not any(isinstance(i, Telegram) and i.code == 'PP' for i in items):
            items += client.receive()   # the reply after the garbage
    assert emulator.garbage_bytes > 0

    emulator.inject('split', count=2)
    for _ in range(2):
        assert client.ask(pp).code == 'PP'

    emulator.inject('bad_bcc')
    client.send(pp)
    items = client.receive()
    assert len(items) == 1 and isinstance(items[0], CorruptFrame) and items[0].code == 'PP'

    emulator.inject('drop')
    client.send(pp)
    # The emulator answers in order: had the dropped request had a reply, it would come first.
    assert client.ask(nav200.select_layer(0)) == nav200.select_layer(0)
    assert client.ask(pp).code == 'PP'

    emulator.inject('slow', delay=0.4)
    start = time.monotonic()
    assert client.ask(pp).code == 'PP'
    assert time.monotonic() - start >= 0.4

    emulator.inject('error', code=(1, 7, 9))
    assert _error(client.ask(pp)) == ('P', 1, 7, 9)

    emulator.inject('quality', quality=-1)
    lost = nav200.decode_position(client.ask(pp))
    assert (lost.quality, lost.x, lost.y, lost.reflectors) == (-1, 0.0, 0.0, 0)
    assert nav200.decode_position(client.ask(pp)).quality == 95
    assert emulator.pending_faults == 0

    sent = _recorded(emulator, 12)
    kinds = [s.fault for s in sent]
    assert kinds == ['garbage'] * 3 + ['split'] * 2 + ['bad_bcc', 'drop', None, 'slow',
                                                       'error', 'quality', None]
    # Late, corrupted, missing or invalid replies are nothing a driver may publish.
    assert [s.intact for s in sent] == [True] * 5 + [
        False, False, True, False, False, False, True]
    slow = sent[-4]
    assert slow.written - slow.sampled >= 0.4  # sampled on time, delivered late


def test_faults_wait_for_a_position_reply_unless_any_reply(make) -> None:
    emulator, client = make()
    emulator.inject('drop')
    assert client.ask(nav200.standby()) == nav200.standby()
    assert emulator.pending_faults == 1
    emulator.clear_faults()
    emulator.inject('bad_bcc', any_reply=True)
    client.send(nav200.standby())
    assert isinstance(client.receive()[0], CorruptFrame)
    with pytest.raises(ValueError, match='unknown fault'):
        emulator.inject('fire')


def test_quality_setting_and_a_failing_pose_source(make) -> None:
    calls = []

    def source():
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError('plant simulator not ready')
        return TRUCK

    emulator, client = make(source)
    _positioning(client)
    assert nav200.decode_position(client.ask(nav200.get_position())).is_valid
    lost = nav200.decode_position(client.ask(nav200.get_position()))
    assert lost.quality == -1
    assert emulator.source_errors == 1 and 'not ready' in emulator.last_source_error
    emulator.quality = -2
    assert nav200.decode_position(client.ask(nav200.get_position())).quality == -2
    emulator.quality = 30
    assert nav200.decode_position(client.ask(nav200.get_position())).quality == 30


def test_unplug_and_replug(make) -> None:
    emulator, client = make()
    _positioning(client)
    emulator.unplug()
    assert not emulator.is_present and not os.path.lexists(emulator.path)
    with pytest.raises(serial.SerialException):
        for _ in range(10):  # the hung-up pty reads EIO (or reports readable then fails)
            client.port.write(nav200.get_position().encode())
            client.port.read(1)
    client.port.close()
    emulator.replug()
    assert emulator.is_present and os.path.exists(emulator.path)
    again = Client(emulator.path)
    try:
        # The device kept its mode: only the cable was pulled.
        assert nav200.decode_position(again.ask(nav200.get_position())).is_valid
    finally:
        again.port.close()


def test_scan_period_answers_at_scan_boundaries(make) -> None:
    emulator, client = make(scan_period=0.2)
    _positioning(client)
    client.send(nav200.get_position().encode() * 2)
    assert client.receive()[0].code == 'PP'
    assert client.receive()[0].code == 'PP'
    first, second = _recorded(emulator, 2)
    assert second.sampled - first.sampled >= 0.15


def test_latest_answers_at_once_with_the_fix_of_the_current_revolution(make) -> None:
    count = iter(range(1000))
    emulator, client = make(lambda: (0.01 * next(count), 0.0, 0.0), scan_period=0.5,
                            scan_answer='latest')
    _positioning(client)
    replies = []
    start = time.monotonic()
    for _ in range(3):
        replies.append(nav200.decode_position(client.ask(nav200.get_position())))
    # At once, not at the next boundary: a latency, on the scan head's wall clock.
    assert time.monotonic() - start < 0.3
    # Asked three times within one revolution (unless one just ended): repeats.
    assert len(set(replies)) <= 2
    last = _recorded(emulator, 3)[-1].sampled   # in the last revolution asked in
    wait_until(lambda: time.monotonic() > last + 0.5, 'the scan head to turn on')
    assert nav200.decode_position(client.ask(nav200.get_position())) not in replies
    sent = _recorded(emulator, 4)
    assert all(entry.intact for entry in sent)


def test_setup_delay_holds_back_mode_changes_and_the_layer_only(make) -> None:
    _, client = make(setup_delay=0.4)
    for request in (nav200.standby(), nav200.positioning(), nav200.select_layer(0)):
        start = time.monotonic()
        assert client.ask(request, timeout=2.0).code == nav200.reply_code(request.code)
        assert time.monotonic() - start >= 0.38
    start = time.monotonic()
    assert client.ask(nav200.get_position()).code == 'PP'
    assert time.monotonic() - start < 0.3


def test_bad_constructor_arguments() -> None:
    with pytest.raises(ValueError, match='mount'):
        Nav200Emulator(lambda: TRUCK, mount=(0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match='scan_period'):
        Nav200Emulator(lambda: TRUCK, scan_period=-1.0)
    with pytest.raises(ValueError, match='setup_delay'):
        Nav200Emulator(lambda: TRUCK, setup_delay=-1.0)
    with pytest.raises(ValueError, match='scan_answer'):
        Nav200Emulator(lambda: TRUCK, scan_answer='never')


def test_command_line_emulator(tmp_path, processes: Processes) -> None:
    link = tmp_path / 'nav200'
    emulator = processes.start('-m', 'forklift_nav.nav200_emulator', '--link', str(link),
                               '--pose', '1.5', '-2.0', '0.25', '--mount', '0.5', '0.0', '0.0')
    emulator.wait_until(link.exists, 'the emulator to create its link', 20.0)
    client = Client(str(link))
    try:
        _positioning(client)
        position = nav200.decode_position(client.ask(nav200.get_position()))
        head = nav200.scanner_pose(Pose2D(1.5, -2.0, 0.25), Pose2D(0.5, 0.0, 0.0))
        assert (position.x, position.y) == pytest.approx((head.x, head.y), abs=0.0005)
    finally:
        client.port.close()
    assert emulator.stop(timeout=10.0) == 0, emulator.output()
    assert 'NAV200 emulator on' in emulator.output()
    assert not link.exists()
