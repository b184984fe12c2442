"""NAV200 codec: the worked examples of the protocol note, random round trips, stream framing.

Pure Python: no DDS, no serial port.
"""
import math
import random

import pytest

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D, wrap_angle
from forklift_nav.nav200 import CorruptFrame, Position, ProtocolError, StreamParser, Telegram

HEX = bytes.fromhex

# The requests of the note's §3, byte for byte.
WORKED_REQUESTS = [
    (nav200.standby(), '02 05 53 41 15'),
    (nav200.positioning(), '02 05 50 41 16'),
    (nav200.positioning(4), '02 06 50 4E 04 1E'),
    (nav200.get_position(), '02 05 50 50 07'),
    (nav200.get_position_with_speed(0.5, -0.2), '02 09 50 76 F4 01 38 FF 1F'),
    (nav200.get_position_with_speed(0.5, 0.0, 0.5), '02 0B 50 77 F4 01 00 00 5F 14 90'),
    (nav200.get_position_with_speed(0.5, 0.0, 0.5, absolute=True),
     '02 0B 50 56 F4 01 00 00 5F 14 B1'),
    (nav200.select_layer(0), '02 06 50 4C 00 18'),
    (nav200.set_pose(0, 1.0, 2.0, 0.0), '02 10 50 4D 00 E8 03 00 00 D0 07 00 00 00 00 33'),
    (nav200.version_number(), '02 05 53 56 02'),
    (Telegram('P', 'C', b'\x00'), '02 06 50 43 00 17'),
    (Telegram('P', 'O', HEX('E8 03 00 00 30 75 00 00')), '02 0D 50 4F E8 03 00 00 30 75 00 00 BE'),
    (Telegram('R', 'S', HEX('00 2D')), '02 07 52 53 00 2D 29'),
    (Telegram('U', 'A'), '02 05 55 41 13'),
    (Telegram('D', 'A'), '02 05 44 41 02'),
    (Telegram('D', 'R', HEX('00 FF 00 00 00 00 00 00 00 00')),
     '02 0F 44 52 00 FF 00 00 00 00 00 00 00 00 E4'),
]

POSITION_EXAMPLE = HEX('02 11 50 50 39 30 00 00 7B E5 FF FF 00 40 5F 04 9F')


@pytest.mark.parametrize(('telegram', 'wire'), WORKED_REQUESTS,
                         ids=[t.code for t, _ in WORKED_REQUESTS])
def test_worked_requests_encode_byte_for_byte(telegram: Telegram, wire: str) -> None:
    assert telegram.encode() == HEX(wire)
    assert Telegram.decode(HEX(wire)) == telegram


def test_worked_position_reply_decodes_to_si_units() -> None:
    position = nav200.decode_position(Telegram.decode(POSITION_EXAMPLE))
    assert position == Position(12.345, -6.789, math.pi / 2, 95, 4)
    assert position.is_valid
    assert nav200.position_reply(position).encode() == POSITION_EXAMPLE


def test_worked_replies_of_the_note() -> None:
    version = Telegram.decode(HEX('02 08 53 56 01 02 03 0F'))
    assert nav200.decode_version_number(version) == (1, 2, 3)
    # PN is answered by PA; RS by RG.
    assert nav200.is_reply_to(nav200.positioning(4), Telegram.decode(HEX('02 05 50 41 16')))
    assert nav200.is_reply_to(Telegram('R', 'S', HEX('00 2D')),
                              Telegram.decode(HEX('02 07 52 47 00 2D 3D')))
    # Upload records, the end marker has number 255.
    assert Telegram.decode(HEX('02 0F 55 52 00 03 E8 03 00 00 D0 07 00 00 35')).data[1] == 3
    assert Telegram.decode(HEX('02 0F 55 52 00 FF 00 00 00 00 00 00 00 00 F5')).data[1] == 255
    assert Telegram.decode(HEX('02 07 44 52 00 00 13')).code == 'DR'


def test_worked_error_telegram_decodes_to_words() -> None:
    telegram = Telegram.decode(HEX('02 09 50 45 50 01 02 03 4E'))
    assert nav200.is_error(telegram)
    error = nav200.decode_error(telegram)
    assert (error.function, error.error_class, error.group, error.spec) == ('P', 1, 2, 3)
    assert error.describe() == ('PP failed: standby mode: wrong command '
                                '(class 1: user software error (content of the host telegram))')
    assert nav200.error_reply('P', 'P', 1, 2, 3).encode() == HEX('02 09 50 45 50 01 02 03 4E')
    # Unknown codes still read as something.
    assert 'code 99' in nav200.DeviceError('P', 'P', 99, 99, 99).describe()


def test_binary_angle_conventions() -> None:
    assert nav200.angle_to_counts(math.pi / 2) == 0x4000
    assert nav200.angle_to_counts(-math.pi / 2) == 0xC000
    assert nav200.angle_to_counts(math.pi) == 0x8000
    assert nav200.counts_to_angle(0x8000) == -math.pi
    assert nav200.counts_to_angle(0xC000) == -math.pi / 2
    assert nav200.counts_to_angle(0xFFFF) == pytest.approx(-math.pi / 32768)
    assert nav200.angle_to_counts(2.5 * math.pi) == 0x4000  # wrapped first


def test_quality_codes() -> None:
    assert not Position(0, 0, 0, -1, 0).is_valid
    assert not Position(0, 0, 0, -2, 0).is_valid
    assert not Position(0, 0, 0, 101, 0).is_valid
    assert Position(0, 0, 0, 0, 0).is_valid
    raw = nav200.position_reply(Position(1.0, 2.0, 0.0, -2, 0)).encode()
    assert raw[14] == 0xFE
    assert nav200.decode_position(Telegram.decode(raw)).quality == -2


def test_reply_matching() -> None:
    reply = nav200.position_reply(Position(1.0, 2.0, 0.1, 90, 5))
    for request in (nav200.get_position(), nav200.get_position_with_speed(0.1, 0.0),
                    nav200.get_position_with_speed(0.1, 0.0, 0.1),
                    nav200.get_position_with_speed(0.1, 0.0, 0.1, absolute=True)):
        assert nav200.is_reply_to(request, reply)
    assert not nav200.is_reply_to(nav200.standby(), reply)
    assert not nav200.is_reply_to(nav200.get_position(), Telegram('P', 'P', b'\x00' * 11))
    assert nav200.is_reply_to(nav200.select_layer(2), Telegram('P', 'L', b'\x02'))
    assert not nav200.is_reply_to(nav200.select_layer(2), Telegram('P', 'L', b'\x03'))
    assert nav200.is_reply_to(nav200.version_string(), Telegram('S', 'T', b'any length'))


def test_bad_values_raise_clear_errors() -> None:
    with pytest.raises(ProtocolError, match='vx'):
        nav200.get_position_with_speed(40.0, 0.0)
    with pytest.raises(ProtocolError, match='finite'):
        nav200.get_position_with_speed(math.nan, 0.0, 0.1)
    with pytest.raises(ProtocolError, match='omega'):
        nav200.get_position_with_speed(0.0, 0.0, 10.0)
    with pytest.raises(ProtocolError, match='turn rate'):
        nav200.get_position_with_speed(0.0, 0.0, absolute=True)
    with pytest.raises(ProtocolError, match='layer'):
        nav200.select_layer(256)
    with pytest.raises(ProtocolError, match='sliding mean'):
        nav200.positioning(300)
    with pytest.raises(ProtocolError, match='mm'):
        nav200.set_pose(0, 3.0e6, 0.0, 0.0)
    with pytest.raises(ProtocolError, match='data bytes'):
        Telegram('S', 'T', b'x' * 251).encode()
    with pytest.raises(ProtocolError, match='MODE'):
        Telegram('PP', 'P').encode()
    with pytest.raises(ProtocolError, match='BCC'):
        Telegram.decode(HEX('02 05 50 41 17'))
    with pytest.raises(ProtocolError, match='LEN'):
        Telegram.decode(HEX('02 06 50 41 16'))
    with pytest.raises(ProtocolError, match='not a position reply'):
        nav200.decode_position(nav200.standby())
    with pytest.raises(ProtocolError, match='not an error'):
        nav200.decode_error(nav200.standby())


def test_random_round_trips() -> None:
    rng = random.Random(200)
    for _ in range(2000):
        x, y = rng.uniform(-2.0e6, 2.0e6), rng.uniform(-2.0e6, 2.0e6)
        theta = rng.uniform(-10.0, 10.0)
        quality, count = rng.choice((-2, -1, *range(101))), rng.randrange(256)
        raw = nav200.position_reply(Position(x, y, theta, quality, count)).encode()
        back = nav200.decode_position(Telegram.decode(raw))
        assert abs(back.x - x) <= 0.0005 + 1e-9 and abs(back.y - y) <= 0.0005 + 1e-9
        assert abs(wrap_angle(back.theta - theta)) <= math.pi / 65536 + 1e-12
        assert -math.pi <= back.theta < math.pi
        assert (back.quality, back.reflectors) == (quality, count)

        layer, depth = rng.randrange(255), rng.randrange(256)
        assert nav200.decode_layer(nav200.select_layer(layer)) == layer
        assert nav200.decode_sliding_mean(nav200.positioning(depth)) == depth
        pm = nav200.decode_set_pose(Telegram.decode(nav200.set_pose(layer, x, y, theta).encode()))
        assert pm.layer == layer and abs(pm.x - x) <= 0.0005 + 1e-9
        assert abs(wrap_angle(pm.theta - theta)) <= math.pi / 65536 + 1e-12

        vx, vy, omega = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)
        absolute = rng.random() < 0.5
        speed = nav200.decode_speed(Telegram.decode(
            nav200.get_position_with_speed(vx, vy, omega, absolute=absolute).encode()))
        assert speed.absolute == absolute
        assert abs(speed.vx - vx) <= 0.0005 + 1e-9 and abs(speed.vy - vy) <= 0.0005 + 1e-9
        assert abs(speed.omega - omega) <= 0.5 / nav200.OMEGA_COUNTS_PER_RAD_S + 1e-12

        data = rng.randbytes(rng.randrange(nav200.MAX_DATA + 1))
        telegram = Telegram(chr(rng.randrange(256)), chr(rng.randrange(256)), data)
        assert Telegram.decode(telegram.encode()) == telegram


def _stream(telegrams: list[Telegram]) -> bytes:
    return b''.join(t.encode() for t in telegrams)


def _telegrams(items: list) -> list[Telegram]:
    return [item for item in items if isinstance(item, Telegram)]


def test_parser_frames_by_length_with_stx_inside_payloads() -> None:
    # x = 0x02020202 mm and a heading full of 0x02: STX everywhere in the data.
    nasty = nav200.position_reply(Position(0x02020202 / 1000.0, 2.0, 0.0, 2, 2))
    assert nasty.encode().count(nav200.STX) > 4
    wanted = [nasty, nav200.standby(), Telegram('S', 'T', b'\x02\x02\x05\x02'), nasty]
    parser = StreamParser()
    assert parser.feed(_stream(wanted)) == wanted
    assert parser.discarded == 0 and parser.bcc_errors == 0


def test_parser_reassembles_split_reads_at_every_cut() -> None:
    wanted = [nav200.position_reply(Position(12.345, -6.789, 1.0, 95, 4)), nav200.standby()]
    stream = _stream(wanted)
    for cut in range(1, len(stream)):
        parser = StreamParser()
        assert parser.feed(stream[:cut]) + parser.feed(stream[cut:]) == wanted
    parser = StreamParser()
    assert [t for byte in stream for t in parser.feed(bytes((byte,)))] == wanted


def test_parser_skips_garbage_between_telegrams() -> None:
    rng = random.Random(7)
    wanted, stream = [], b''
    for i in range(300):
        telegram = nav200.position_reply(Position(i * 0.01, -i * 0.02, i * 0.01, 90, 5))
        garbage = bytes(b for b in rng.randbytes(rng.randrange(30)) if b != nav200.STX)
        wanted.append(telegram)
        stream += garbage + telegram.encode()
    parser = StreamParser()
    got = []
    index = 0
    while index < len(stream):  # random split reads
        step = rng.randint(1, 40)
        got += parser.feed(stream[index:index + step])
        index += step
    assert _telegrams(got) == wanted


def test_parser_survives_stray_stx_and_long_fake_lengths() -> None:
    reply = nav200.position_reply(Position(1.0, 2.0, 3.0, 80, 4))
    parser = StreamParser()
    # A fake header claiming 240 bytes must not hide the complete reply behind it.
    assert parser.feed(b'\x02\xf0\x41' + reply.encode()) == [reply]
    # LEN below 5 is not a frame.
    assert parser.feed(b'\x02\x03\x02\x00' + reply.encode()) == [reply]
    # A fake header of the same length as the reply: its trial frame fails, the reply is kept.
    items = parser.feed(b'\x02\x11\x50\x50' + reply.encode())
    assert _telegrams(items) == [reply]
    assert all(isinstance(i, CorruptFrame) for i in items if i != reply)
    assert parser.pending == 0


def test_parser_rejects_frames_that_only_pass_the_xor() -> None:
    reply = nav200.position_reply(Position(1.0, 2.0, 3.0, 80, 4))
    parser = StreamParser()
    fakes = encode_raw(0x00, 0x41) + encode_raw(0x50, 0x01) + encode_raw(0x70, 0x50)
    assert parser.feed(fakes + reply.encode()) == [reply]
    assert parser.bcc_errors == 0 and parser.discarded == len(fakes)
    # Error telegrams keep any MODE byte: the device's choice is undocumented.
    error = Telegram('\x00', 'E', b'P\x01\x07\x03')
    assert parser.feed(error.encode()) == [error]


def encode_raw(mode: int, func: int) -> bytes:
    body = bytes((nav200.STX, 5, mode, func))
    return body + bytes((nav200.bcc(body),))


def test_parser_resynchronises_after_a_bad_bcc() -> None:
    good = nav200.position_reply(Position(1.0, 2.0, 3.0, 80, 4))
    bad = bytearray(good.encode())
    bad[5] ^= 0x10
    parser = StreamParser()
    items = parser.feed(bytes(bad) + good.encode() + nav200.standby().encode())
    assert isinstance(items[0], CorruptFrame) and items[0].raw == bytes(bad)
    assert items[0].code == 'PP'
    assert _telegrams(items) == [good, nav200.standby()]
    assert parser.bcc_errors == 1 and parser.frames == 2


def test_parser_never_yields_a_corrupted_telegram() -> None:
    rng = random.Random(11)
    reply = nav200.position_reply(Position(4.321, -1.234, 0.7, 77, 6))
    for _ in range(500):
        raw = bytearray(reply.encode())
        raw[rng.randrange(1, len(raw))] ^= 1 << rng.randrange(8)  # one bit flipped
        parser = StreamParser()
        assert reply not in parser.feed(bytes(raw))


def test_parser_buffer_is_bounded_and_reset_forgets() -> None:
    parser = StreamParser(max_buffer=64)
    assert parser.feed(b'\x02\xff' + bytes(200)) == []
    assert parser.pending <= 64
    parser.reset()
    assert parser.pending == 0
    assert parser.feed(nav200.standby().encode()) == [nav200.standby()]


def test_mount_transforms_invert_each_other() -> None:
    rng = random.Random(3)
    for _ in range(500):
        truck = Pose2D(rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-math.pi, math.pi))
        mount = Pose2D(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi))
        back = nav200.truck_pose(nav200.scanner_pose(truck, mount), mount)
        assert back.x == pytest.approx(truck.x, abs=1e-9)
        assert back.y == pytest.approx(truck.y, abs=1e-9)
        assert wrap_angle(back.theta - truck.theta) == pytest.approx(0.0, abs=1e-12)
    # A scanner 1 m ahead of O_b on a truck facing +y sits 1 m further along +y.
    head = nav200.scanner_pose(Pose2D(2.0, 3.0, math.pi / 2), Pose2D(1.0, 0.0, 0.0))
    assert (head.x, head.y) == pytest.approx((2.0, 4.0))


def test_scanner_velocity_matches_finite_differences() -> None:
    """The scanner-frame velocity is what the scanner pose itself does over a short step."""
    rng = random.Random(5)
    dt = 1e-6
    for _ in range(200):
        truck = Pose2D(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi))
        mount = Pose2D(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi))
        vx, omega = rng.uniform(-2, 2), rng.uniform(-1, 1)
        c, s = math.cos(truck.theta), math.sin(truck.theta)
        moved = Pose2D(truck.x + c * vx * dt, truck.y + s * vx * dt, truck.theta + omega * dt)
        a, b = nav200.scanner_pose(truck, mount), nav200.scanner_pose(moved, mount)
        # World-frame scanner velocity, expressed in the scanner's own frame.
        wx, wy = (b.x - a.x) / dt, (b.y - a.y) / dt
        sx, sy = nav200.rotate(wx, wy, -a.theta)
        got = nav200.scanner_velocity(vx, 0.0, omega, mount)
        assert got == pytest.approx((sx, sy, omega), abs=1e-4)
