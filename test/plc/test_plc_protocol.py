"""The PC-PLC codec, stream parser and PC-side rules, without DDS or serial ports."""
import dataclasses
import itertools
import math
from pathlib import Path
import random
import re

import pytest

from forklift_nav.plc.commander import CountUnwrapper, Hold, PcCommander
from forklift_nav.plc.protocol import (
    CommandFrame,
    crc16_modbus,
    decode_command,
    decode_feedback,
    encode_command,
    encode_feedback,
    encode_frame,
    EncodeError,
    Fault,
    Feedback,
    FrameParser,
    MIN_COMMAND_GAP,
    Reject,
    StatusBits,
    TYPE_COMMAND,
    TYPE_FEEDBACK,
)

DOC = Path(__file__).resolve().parents[2] / 'docs' / 'plc-protocol.md'

# The test vectors of docs/plc-protocol.md section 8, copied by hand: the document is the
# reference, so the codec must reproduce it (and test_vectors_are_in_the_document checks the
# copy).
COMMAND_VECTORS = [
    (CommandFrame(0, 0.0, 0.0, False), 'A5 05 01 00 00 00 00 00 00 1D 58'),
    (CommandFrame(1, 1.0, 0.5, True), 'A5 05 01 01 E8 03 88 13 01 30 00'),
    (CommandFrame(255, -1.5, -1.5708, True), 'A5 05 01 FF 24 FA A4 C2 01 98 CB'),
    (CommandFrame(42, 0.165, 0.0165, True), 'A5 05 01 2A A5 00 A5 00 01 87 68'),
]
FEEDBACK_VECTORS = [
    (Feedback(7, 1, StatusBits.ENABLED, Fault.NONE, Reject.NONE, 0.998, 0.4999, 0.012, 123456,
              5214, 0),
     'A5 14 81 07 01 01 00 00 E6 03 87 13 0C 00 40 E2 01 00 5E 14 00 00 00 00 71 DD'),
    (Feedback(200, 255, StatusBits.FAULT | StatusBits.WATCHDOG, Fault.WATCHDOG, Reject.NONE, 0.0,
              -1.5708, 0.0, -2, -16384, 3),
     'A5 14 81 C8 FF 18 01 00 00 00 A4 C2 00 00 FE FF FF FF 00 C0 FF FF 03 00 E1 43'),
    (Feedback(8, 1, StatusBits.ENABLED, Fault.NONE, Reject.SPEED, -0.25, 0.0, -1.5, 2 ** 31 - 1,
              0, 65535),
     'A5 14 81 08 01 01 00 01 06 FF 00 00 24 FA FF FF FF 7F 00 00 00 00 FF FF 0A A1'),
    (Feedback(9, 3, StatusBits.ESTOP | StatusBits.FAULT, Fault.ESTOP, Reject.NONE, 0.0, 0.0,
              0.0, 0, 0, 0),
     'A5 14 81 09 03 0A 03 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 BA 5E'),
]


def crc16_modbus_reference(data: bytes) -> int:
    """CRC-16/MODBUS straight from its Rocksoft model, not from the codec's reflected table.

    Width 16, poly 0x8005, init 0xFFFF, refin, refout, xorout 0: an MSB-first register with
    explicit bit reflection.
    """
    def reflect(value: int, bits: int) -> int:
        return int(format(value, f'0{bits}b')[::-1], 2)
    crc = 0xFFFF
    for byte in data:
        crc ^= reflect(byte, 8) << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return reflect(crc, 16)


# -- CRC ----------------------------------------------------------------------------------

def test_crc_check_value_and_known_modbus_frames() -> None:
    assert crc16_modbus(b'123456789') == 0x4B37                # catalogued check value
    assert crc16_modbus_reference(b'123456789') == 0x4B37
    # Modbus RTU "read holding registers" requests, CRC low byte first as on the wire.
    for frame in ('01 03 00 00 00 01 84 0A', '01 03 00 00 00 0A C5 CD'):
        raw = bytes.fromhex(frame)
        assert crc16_modbus(raw[:-2]).to_bytes(2, 'little') == raw[-2:]
        assert crc16_modbus(raw) == 0                           # residue of MODBUS is 0


def test_crc_matches_reference_on_random_data() -> None:
    rng = random.Random(4)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
        assert crc16_modbus(data) == crc16_modbus_reference(data)


# -- the document's vectors -----------------------------------------------------------------

@pytest.mark.parametrize(('command', 'wire'), COMMAND_VECTORS)
def test_command_vectors(command: CommandFrame, wire: str) -> None:
    raw = bytes.fromhex(wire)
    assert encode_command(command) == raw
    assert crc16_modbus_reference(raw[:-2]) == int.from_bytes(raw[-2:], 'little')
    frames = FrameParser([TYPE_COMMAND]).feed(raw)
    assert [decode_command(f) for f in frames] == [command]


@pytest.mark.parametrize(('feedback', 'wire'), FEEDBACK_VECTORS)
def test_feedback_vectors(feedback: Feedback, wire: str) -> None:
    raw = bytes.fromhex(wire)
    assert encode_feedback(feedback) == raw
    assert crc16_modbus_reference(raw[:-2]) == int.from_bytes(raw[-2:], 'little')
    frames = FrameParser([TYPE_FEEDBACK]).feed(raw)
    assert [decode_feedback(f) for f in frames] == [feedback]


def test_vectors_are_in_the_document() -> None:
    text = DOC.read_text()
    in_doc = set(re.findall(r'`((?:[0-9A-F]{2} )+[0-9A-F]{2})`', text))
    ours = {wire for _, wire in COMMAND_VECTORS + FEEDBACK_VECTORS}
    assert ours <= in_doc
    assert '0x4B37' in text


# -- round trips --------------------------------------------------------------------------

def test_round_trips_of_random_values() -> None:
    rng = random.Random(7)
    for _ in range(500):
        cmd = CommandFrame(rng.randrange(256), rng.uniform(-32.7, 32.7), rng.uniform(-3.27, 3.27),
                      rng.random() < 0.5)
        (frame,) = FrameParser([TYPE_COMMAND]).feed(encode_command(cmd))
        back = decode_command(frame)
        assert (back.seq, back.enable, back.reserved) == (cmd.seq, cmd.enable, 0)
        assert abs(back.v - cmd.v) <= 0.5e-3 + 1e-12
        assert abs(back.delta - cmd.delta) <= 0.5e-4 + 1e-12

        fb = Feedback(rng.randrange(256), rng.randrange(256), rng.randrange(256),
                      rng.randrange(256), rng.randrange(256), rng.uniform(-32.7, 32.7),
                      rng.uniform(-3.27, 3.27), rng.uniform(-32.7, 32.7),
                      rng.randrange(-2 ** 31, 2 ** 31), rng.randrange(-2 ** 31, 2 ** 31),
                      rng.randrange(65536))
        (frame,) = FrameParser([TYPE_FEEDBACK]).feed(encode_feedback(fb))
        got = decode_feedback(frame)
        assert (got.seq, got.cmd_seq, got.status, got.fault, got.reject, got.drive_count,
                got.steer_count, got.crc_errors) == (fb.seq, fb.cmd_seq, fb.status, fb.fault,
                                                     fb.reject, fb.drive_count, fb.steer_count,
                                                     fb.crc_errors)
        assert abs(got.v - fb.v) <= 0.5e-3 + 1e-12
        assert abs(got.delta - fb.delta) <= 0.5e-4 + 1e-12
        assert abs(got.delta_rate - fb.delta_rate) <= 0.5e-3 + 1e-12


@pytest.mark.parametrize('command', [
    CommandFrame(0, math.nan, 0.0, True), CommandFrame(0, 0.0, math.inf, True),
    CommandFrame(0, 32.768, 0.0, True), CommandFrame(0, 0.0, -3.2769, True),
    CommandFrame(256, 0.0, 0.0, True), CommandFrame(-1, 0.0, 0.0, True),
    CommandFrame(0, 0.0, 0.0, True, reserved=0x01),
    CommandFrame(0, 0.0, 0.0, True, reserved=0x100)])
def test_out_of_range_command_is_not_encoded(command: CommandFrame) -> None:
    with pytest.raises(EncodeError):
        encode_command(command)


@pytest.mark.parametrize('change', [
    {'v': math.nan}, {'delta_rate': 40.0}, {'drive_count': 2 ** 31}, {'status': 256},
    {'crc_errors': -1}, {'cmd_seq': 300}])
def test_out_of_range_feedback_is_not_encoded(change: dict) -> None:
    fields = {**dataclasses.asdict(FEEDBACK_VECTORS[0][0]), **change}
    with pytest.raises(EncodeError):
        encode_feedback(Feedback(**fields))


# -- the stream parser ----------------------------------------------------------------------

def _commands(n: int, seed: int = 1) -> list[CommandFrame]:
    rng = random.Random(seed)
    return [CommandFrame(i % 256, round(rng.uniform(-1.5, 1.5), 3),
                         round(rng.uniform(-1.5, 1.5), 4), bool(i % 2)) for i in range(n)]


def test_garbage_alone_gives_no_frames() -> None:
    parser = FrameParser([TYPE_COMMAND])
    rng = random.Random(3)
    noise = bytes(rng.randrange(256) for _ in range(5000)) + b'\xa5\x05\x01' * 50
    assert parser.feed(noise) == []
    assert parser.frames == 0
    assert parser.garbage_bytes > 4000


def test_frames_are_found_between_garbage() -> None:
    rng = random.Random(5)
    commands = _commands(50)
    stream = b''.join(bytes(rng.randrange(256) for _ in range(rng.randrange(0, 30)))
                      + encode_command(c) for c in commands)
    parser = FrameParser([TYPE_COMMAND])
    assert [decode_command(f) for f in parser.feed(stream)] == commands


def test_split_reads_byte_by_byte_and_random_chunks() -> None:
    commands = _commands(40)
    stream = b''.join(encode_command(c) for c in commands)
    parser = FrameParser([TYPE_COMMAND])
    got = [f for b in stream for f in parser.feed(bytes((b,)))]
    assert [decode_command(f) for f in got] == commands
    rng = random.Random(9)
    parser, got, i = FrameParser([TYPE_COMMAND]), [], 0
    while i < len(stream):
        n = rng.randrange(1, 30)
        got += parser.feed(stream[i:i + n])
        i += n
    assert [decode_command(f) for f in got] == commands
    assert parser.garbage_bytes == parser.crc_errors == 0


def test_start_bytes_and_headers_inside_payloads() -> None:
    # v = 0xA5 mm/s and delta = 0x05A5 units put SOF and a whole command header into payloads.
    tricky = [CommandFrame(0xA5, 0.165, 0.0165, True), CommandFrame(0x05, 0.165, 0.1445, True),
              CommandFrame(0xA5, -0.001, 0.0, True)]
    stream = b''.join(encode_command(c) for c in tricky)
    assert stream.count(0xA5) > 3
    parser = FrameParser([TYPE_COMMAND])
    assert [decode_command(f) for f in parser.feed(stream)] == tricky
    assert parser.crc_errors == parser.garbage_bytes == 0


def test_bad_crc_costs_only_that_frame() -> None:
    a, b, c = _commands(3)
    bad = bytearray(encode_command(b))
    bad[5] ^= 0x10
    parser = FrameParser([TYPE_COMMAND])
    got = parser.feed(encode_command(a) + bytes(bad) + encode_command(c))
    assert [decode_command(f) for f in got] == [a, c]
    assert parser.crc_errors == 1


def test_corrupt_frame_with_a_header_in_its_payload() -> None:
    # After the CRC error the search restarts inside the payload, finds the false header
    # A5 05 01 there, fails its CRC too, and still gets the next real frame.
    inner = bytearray(encode_command(CommandFrame(0x05, 0.165, 0.1445, True)))
    inner[-1] ^= 0x01
    good = COMMAND_VECTORS[1][0]
    parser = FrameParser([TYPE_COMMAND])
    assert [decode_command(f) for f in parser.feed(bytes(inner) + encode_command(good))] \
        == [good]
    assert parser.crc_errors == 2


def test_truncated_frame_does_not_hide_the_next_one() -> None:
    # The truncated header swallows the start of the next frame; the CRC check fails and the
    # search restarts right after the broken SOF, inside the swallowed bytes.
    a, b = _commands(2)
    parser = FrameParser([TYPE_COMMAND])
    got = parser.feed(encode_command(a)[:6] + encode_command(b))
    assert [decode_command(f) for f in got] == [b]
    assert parser.crc_errors == 1


def test_other_direction_and_unknown_types_are_skipped() -> None:
    fb = FEEDBACK_VECTORS[0][0]
    cmd = COMMAND_VECTORS[1][0]
    parser = FrameParser([TYPE_COMMAND])
    got = parser.feed(encode_feedback(fb) + encode_frame(0x42, 0, b'\x00' * 5)
                      + encode_command(cmd))
    assert [decode_command(f) for f in got] == [cmd]
    assert parser.crc_errors == 0


# -- PC-side rules (docs section 6) --------------------------------------------------------

def _feedback(status: int = StatusBits.ENABLED, fault: int = Fault.NONE) -> Feedback:
    return Feedback(0, 0, int(status), int(fault), 0, 0.0, 0.0, 0.0, 0, 0, 0)


def test_pc_sends_enable_off_until_a_set_point_arrives() -> None:
    pc = PcCommander(period=0.05, timeout=0.3)
    first = pc.next_command(0.0)
    assert (first.v, first.enable) == (0.0, False)
    assert pc.due() == pytest.approx(0.05)
    pc.submit(0.8, 0.3, 0.02)
    assert pc.due() == pytest.approx(0.02)                     # sent at once
    cmd = pc.next_command(0.02)
    # Enabled, with the ramp of PC-9 starting at the wheel's speed (it stands).
    assert (cmd.seq, cmd.v, cmd.delta, cmd.enable) == (1, 0.0, 0.3, True)


def test_pc_schedule_fixed_rate_and_immediate_frames() -> None:
    pc = PcCommander(period=0.05, timeout=0.3)
    pc.next_command(0.0)                                       # a periodic frame ...
    pc.submit(0.1, 0.0, 0.0003)
    assert pc.due() == pytest.approx(0.0003)                   # ... does not delay a set point
    pc.next_command(0.0003)
    assert pc.due() == pytest.approx(0.0503)                   # the period restarts from it
    pc.submit(0.2, 0.0, 0.001)                                 # immediate frames: one per gap
    assert pc.due() == pytest.approx(0.0003 + MIN_COMMAND_GAP)
    pc.next_command(pc.due())
    start = pc.due()
    pc.next_command(start)                                     # nothing new: fixed rate
    assert pc.due() == pytest.approx(start + 0.05)
    pc.next_command(start + 0.058)                             # woken up late ...
    assert pc.due() == pytest.approx(start + 0.10)             # ... the grid holds
    pc.next_command(1.0)                                       # after a stall: a new grid
    assert pc.due() == pytest.approx(1.05)


def test_pc_brakes_on_a_late_set_point_and_sends_zero_speed_keeping_the_angle_when_stale():
    pc = PcCommander(period=0.05, timeout=0.3)
    pc.measure(1.0)                                            # rolling at the set point
    pc.submit(1.0, -0.4, 0.0)
    assert pc.next_command(0.15).v == 1.0                      # younger than LATE x timeout
    late = pc.next_command(0.2)                                # older: the controlled stop
    assert (late.v, late.delta) == (pytest.approx(1.0 - 1.5 * 0.05), -0.4)
    assert not pc.stale(0.3) and pc.stale(0.31)
    cmd = pc.next_command(0.31)
    assert (cmd.v, cmd.delta, cmd.enable) == (0.0, -0.4, True)
    pc.submit(1.0, -0.4, 0.32)                                 # it comes: a ramp, not a step
    pc.measure(0.8)
    assert pc.next_command(0.33).v == pytest.approx(0.8)


def test_pc_ramps_back_from_a_late_brake_at_a_max():
    pc = PcCommander(period=0.05, timeout=0.3)
    pc.measure(1.0)
    pc.submit(1.0, 0.0, 0.0)
    pc.next_command(0.05)
    braked = [pc.next_command(t).v for t in (0.2, 0.25)]
    assert braked[0] > braked[1] > 0.0
    pc.submit(1.0, 0.0, 0.27)
    back = [pc.next_command(t).v for t in (0.27, 0.32, 0.37)]
    assert back[0] == pytest.approx(braked[1] + 1.0 * 0.02)    # a_max over the 20 ms since
    assert back[1] == pytest.approx(back[0] + 1.0 * 0.05)


def test_pc_rearms_after_a_link_trip() -> None:
    pc = PcCommander()
    pc.submit(0.5, 0.0, 0.0)
    pc.observe(_feedback(StatusBits.FAULT | StatusBits.WATCHDOG, Fault.WATCHDOG))
    assert pc.hold is Hold.LINK_TRIP
    assert pc.next_command(0.01).enable is False
    pc.observe(_feedback(StatusBits(0)))                           # the PLC cleared its latch
    assert pc.hold is Hold.NONE
    assert pc.next_command(0.02).enable is True


@pytest.mark.parametrize('stop', [_feedback(StatusBits.ESTOP | StatusBits.FAULT, Fault.ESTOP),
                                  _feedback(StatusBits.MANUAL),
                                  _feedback(StatusBits.FAULT, Fault.DRIVE)])
def test_pc_needs_a_zero_speed_set_point_after_a_stop(stop: Feedback) -> None:
    pc = PcCommander()
    pc.submit(0.5, 0.1, 0.0)
    pc.observe(stop)
    assert pc.hold is Hold.STOP
    pc.submit(0.5, 0.1, 0.01)
    pc.observe(_feedback(StatusBits(0)))
    assert pc.hold is Hold.AWAIT_ZERO
    assert pc.next_command(0.02).enable is False
    pc.submit(0.4, 0.1, 0.03)                                  # still moving: no restart
    assert pc.next_command(0.03).enable is False
    pc.submit(0.0, 0.1, 0.04)
    assert pc.next_command(0.04).enable is True


def _ramp(pc: PcCommander, v: float, delta: float, t0: float, dt: float,
          frames: int) -> list[float]:
    """The v of `frames` frames `dt` apart while `v` is submitted before each one."""
    sent = []
    for k in range(frames):
        pc.submit(v, delta, t0 + k * dt)
        sent.append(pc.next_command(t0 + k * dt).v)
    return sent


def test_pc_ramps_from_the_measured_speed_after_a_link_trip_not_a_step() -> None:
    # The finding: after a restart the controller's full-speed set point went out at once.
    pc = PcCommander(period=0.05, timeout=0.3, a_max=1.0)
    pc.observe(_feedback(StatusBits.FAULT | StatusBits.WATCHDOG, Fault.WATCHDOG))
    pc.measure(0.0)                                            # the PLC has stopped the truck
    pc.submit(1.47, 0.0, 0.0)
    assert pc.next_command(0.0).enable is False
    pc.observe(_feedback(StatusBits(0)))                       # latch cleared: re-arm
    sent = _ramp(pc, 1.47, 0.0, 0.1, 0.05, 40)
    assert sent[0] == 0.0                                      # from the wheel's speed
    assert all(b - a <= 1.0 * 0.05 + 1e-12 for a, b in itertools.pairwise(sent))
    assert sent[:3] == pytest.approx([0.0, 0.05, 0.10])
    assert sent[-1] == 1.47 and not pc.ramping                 # met, then passed unchanged


@pytest.mark.parametrize('start', ['start', 'stale', 'link trip'])
def test_pc_ramps_after_every_kind_of_zero_speed(start: str) -> None:
    pc = PcCommander(period=0.05, timeout=0.3, a_max=1.0)
    pc.measure(0.0)
    pc.next_command(0.0)                                       # ENABLE off: no set point yet
    if start == 'stale':
        _ramp(pc, 0.0, 0.0, 0.05, 0.05, 1)                     # met at standstill ...
        pc.next_command(0.5)                                   # ... then none for 0.45 s
    elif start == 'link trip':
        _ramp(pc, 0.0, 0.0, 0.05, 0.05, 1)
        pc.observe(_feedback(StatusBits.FAULT | StatusBits.WATCHDOG, Fault.WATCHDOG))
        pc.next_command(0.5)
        pc.observe(_feedback(StatusBits(0)))
    pc.measure(0.2)                                            # the wheel still turns
    sent = _ramp(pc, 1.0, 0.0, 0.6, 0.05, 3)
    assert sent == pytest.approx([0.2, 0.25, 0.3])


def test_pc_passes_normal_driving_through_unchanged() -> None:
    # The controller limits its own commands; once the ramp has met them they pass as they are.
    pc = PcCommander(period=0.05, timeout=0.3, a_max=1.0)
    pc.measure(0.0)
    pc.submit(0.0, 0.0, 0.0)
    assert pc.next_command(0.0).v == 0.0 and not pc.ramping   # met at standstill
    t, v, sent, wanted = 0.0, 0.0, [], []
    for k in range(1, 60):                                     # 10 Hz, 0.1 m/s steps and back
        t = k * 0.1
        v = min(1.2, v + 0.1) if k < 30 else max(-0.3, v - 0.1)
        pc.submit(v, 0.05 * math.sin(k), t)
        frame = pc.next_command(t)
        sent.append((frame.v, frame.delta, frame.enable))
        wanted.append((v, 0.05 * math.sin(k), True))
        pc.measure(v - 0.05)                                   # a lagging wheel changes nothing
    assert sent == wanted
    assert not pc.ramping


def test_pc_ramp_follows_a_falling_set_point_at_once() -> None:
    pc = PcCommander(period=0.05, timeout=0.3, a_max=1.0)
    pc.measure(0.0)
    sent = _ramp(pc, 1.0, 0.0, 0.0, 0.05, 5)                  # ramping: 0 .. 0.2
    assert sent[-1] == pytest.approx(0.2) and pc.ramping
    pc.submit(0.1, 0.0, 0.25)
    assert pc.next_command(0.25).v == 0.1                      # below the ramp: at once
    assert not pc.ramping
    pc.measure(0.3)
    pc.observe(_feedback(StatusBits.FAULT | StatusBits.WATCHDOG, Fault.WATCHDOG))
    pc.next_command(0.3)
    pc.observe(_feedback(StatusBits(0)))
    assert _ramp(pc, -0.5, 0.0, 0.35, 0.05, 2) == pytest.approx([0.0, -0.05])  # reversing:
    #                                                          stop at once, then ramp


def test_pc_ramp_step_is_real_time_capped_at_one_period() -> None:
    pc = PcCommander(period=0.05, timeout=0.3, a_max=1.0)
    pc.measure(0.0)
    pc.submit(1.0, 0.0, 0.0)
    pc.next_command(0.0)
    pc.submit(1.0, 0.0, 0.01)
    assert pc.next_command(0.01).v == pytest.approx(0.01)      # an immediate frame 10 ms on
    pc.submit(1.0, 0.0, 0.25)
    assert pc.next_command(0.25).v == pytest.approx(0.06)      # a late one: one period


def test_pc_block_stops_under_control_and_needs_a_zero_speed_set_point() -> None:
    pc = PcCommander(period=0.05, timeout=0.3, a_max=1.0, fault_deceleration=1.5)
    pc.measure(1.0)
    _ramp(pc, 1.0, 0.1, 0.0, 0.05, 2)                          # following at 1.0 m/s
    assert pc.block('two publishers') == (True, False)
    assert pc.block('two publishers') == (False, False)        # started once
    frames = [pc.next_command(0.1 + 0.05 * k) for k in range(1, 16)]   # no set points
    speeds = [f.v for f in frames]
    assert speeds[:3] == pytest.approx([0.925, 0.85, 0.775])   # 1.5 m/s^2, from the sent v
    assert speeds[-1] == 0.0 and all(f.enable for f in frames)
    assert pc.block('') == (False, True)
    assert pc.hold is Hold.AWAIT_ZERO                          # never restarts by itself
    pc.submit(0.5, 0.1, 1.0)
    assert pc.next_command(1.0).enable is False
    pc.submit(0.0, 0.1, 1.05)
    assert pc.next_command(1.05).enable is True


def test_pc_block_ramps_from_the_slower_of_sent_and_measured() -> None:
    pc = PcCommander(period=0.05, timeout=0.3)
    pc.measure(0.0)
    pc.submit(0.0, 0.0, 0.0)
    pc.next_command(0.0)
    pc.submit(1.0, 0.0, 0.05)                                  # a foreign step got through
    assert pc.next_command(0.05).v == 1.0
    pc.measure(0.04)                                           # the PLC's ramp has only begun
    pc.block('a second publisher')
    assert pc.next_command(0.1).v == 0.0                       # not 0.925 m/s from 1.0


def test_pc_final_frame_is_safe() -> None:
    pc = PcCommander()
    pc.submit(1.2, 0.7, 0.0)
    last = pc.final_command()
    assert (last.v, last.delta, last.enable) == (0.0, 0.7, False)


def test_drive_count_unwraps_across_the_32_bit_boundary() -> None:
    unwrap = CountUnwrapper()
    assert unwrap.update(2 ** 31 - 10) == 2 ** 31 - 10
    assert unwrap.update(-2 ** 31 + 5) == 2 ** 31 + 5           # wrapped forwards
    assert unwrap.update(2 ** 31 - 1) == 2 ** 31 - 1             # and back
