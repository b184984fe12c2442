"""The PC-PLC serial protocol of docs/plc-protocol.md: frames, CRC and the stream parser.

Pure Python, no ROS and no I/O. SI units and radians at this module's interface; fixed-point
integers only inside the frames. The PLC emulator and the bridge node both use it, so the two
ends cannot drift apart; the document is the reference for a PLC programmer. The PC-side
rules are `plc.commander`.
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import enum
import math
import struct

SOF = 0xA5
HEADER_SIZE = 4        # SOF, LEN, TYPE, SEQ
CRC_SIZE = 2

TYPE_COMMAND = 0x01    # PC -> PLC
TYPE_FEEDBACK = 0x81   # PLC -> PC

# Fixed-point scales of the payload fields: integer = SI value * scale. Decoding divides by
# the integer scale, so 8662 reads back as exactly 0.8662.
SPEED_SCALE = 1000     # 1 mm/s
ANGLE_SCALE = 10000    # 0.1 mrad
RATE_SCALE = 1000      # 1 mrad/s

FLAG_ENABLE = 0x01

# Timing of the protocol (docs/plc-protocol.md, section 5), seconds.
PLC_CYCLE = 0.01             # the PLC's control loop, 100 Hz
COMMAND_PERIOD = 0.05        # the PC's fixed command rate, 20 Hz (the bridge's default)
MIN_COMMAND_GAP = 0.01       # the PC never sends two command frames closer than this
FEEDBACK_PERIOD = 0.04       # the PLC's feedback rate, 25 Hz
WATCHDOG_TIMEOUT = 0.2       # no valid command frame for this long: the PLC trips
CRC_BURST_COUNT = 3          # this many CRC errors ...
CRC_BURST_WINDOW = 0.5       # ... within this window: the PLC trips

_COMMAND = struct.Struct('<hhB')
_FEEDBACK = struct.Struct('<BBBBhhhiiH')
PAYLOAD_SIZES = {TYPE_COMMAND: _COMMAND.size, TYPE_FEEDBACK: _FEEDBACK.size}

INT16 = (-32768, 32767)
INT32 = (-2 ** 31, 2 ** 31 - 1)


class StatusBits(enum.IntFlag):
    """The status bits of a feedback frame."""

    ENABLED = 0x01      # the PLC follows the PC's set points
    ESTOP = 0x02        # the emergency-stop chain is open (live input)
    MANUAL = 0x04       # the operator's mode switch is on manual (live input)
    FAULT = 0x08        # the fault code is not NONE
    WATCHDOG = 0x10     # a watchdog trip is latched


class Fault(enum.IntEnum):
    """Fault codes: why the PLC is tripped (the first cause is kept until cleared)."""

    NONE = 0x00
    WATCHDOG = 0x01          # no valid command frame for WATCHDOG_TIMEOUT
    CRC_BURST = 0x02         # CRC_BURST_COUNT CRC errors within CRC_BURST_WINDOW
    ESTOP = 0x03             # emergency stop
    DRIVE = 0x10             # drive inverter / motor fault
    STEERING = 0x11          # steering inverter / motor fault
    DRIVE_ENCODER = 0x12
    STEERING_ENCODER = 0x13


LINK_FAULTS = frozenset({Fault.WATCHDOG, Fault.CRC_BURST})
# Plain-int masks for the per-frame paths (IntFlag arithmetic costs ~1 us per operation).
_ENABLED, _ESTOP, _MANUAL, _FAULT, _WATCHDOG = (int(s) for s in (
    StatusBits.ENABLED, StatusBits.ESTOP, StatusBits.MANUAL, StatusBits.FAULT,
    StatusBits.WATCHDOG))


class Reject(enum.IntEnum):
    """Why the PLC refused the most recent command frame (NONE: it was accepted)."""

    NONE = 0
    SPEED = 1        # |v_d| beyond the PLC's speed limit
    STEERING = 2     # |delta_d| beyond the PLC's steering limit
    FLAGS = 3        # a reserved flag bit was set


def code_name(enum_type: type[enum.IntEnum], code: int) -> str:
    """Name of a fault or reject code, or its hex value if the PLC sent an unknown one."""
    try:
        return enum_type(code).name
    except ValueError:
        return f'UNKNOWN_0x{code:02X}'


class EncodeError(ValueError):
    """A value cannot be put into a frame (not finite, or outside the field's range)."""


# -- CRC-16/MODBUS: poly 0x8005 reflected (0xA001), init 0xFFFF, refin/refout, xorout 0 --------

def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16_modbus(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/MODBUS of `data` (check value of b'123456789' is 0x4B37)."""
    crc = 0xFFFF
    for byte in data:
        crc = (crc >> 8) ^ _CRC_TABLE[(crc ^ byte) & 0xFF]
    return crc


# -- Frames --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Frame:
    """A frame that passed the header and CRC checks; the payload is still raw."""

    type: int
    seq: int
    payload: bytes


def encode_frame(frame_type: int, seq: int, payload: bytes) -> bytes:
    """SOF, LEN, TYPE, SEQ, payload, then the CRC (low byte first) over all of those."""
    if not 0 <= seq <= 0xFF:
        raise EncodeError(f'sequence number {seq} is not a byte')
    if not 0 <= frame_type <= 0xFF or len(payload) > 0xFF:
        raise EncodeError(f'frame type {frame_type} or payload length {len(payload)} too big')
    body = bytes((SOF, len(payload), frame_type, seq)) + payload
    return body + struct.pack('<H', crc16_modbus(body))


def _fixed(name: str, value: float, scale: int, limits: tuple[int, int]) -> int:
    """SI value -> integer (value * scale, rounded to nearest); refuses what cannot fit."""
    if not math.isfinite(value):
        raise EncodeError(f'{name} = {value} is not finite')
    q = round(value * scale)
    if not limits[0] <= q <= limits[1]:
        raise EncodeError(f'{name} = {value} is outside the frame range '
                          f'[{limits[0] / scale:g}, {limits[1] / scale:g}]')
    return q


def _integer(name: str, value: int, limits: tuple[int, int]) -> int:
    if not limits[0] <= value <= limits[1]:
        raise EncodeError(f'{name} = {value} is outside [{limits[0]}, {limits[1]}]')
    return value


def saturate(value: float, scale: int, limits: tuple[int, int] = INT16) -> float:
    """Clamp a measurement to what its field can hold (the PLC does this for feedback only)."""
    return min(max(value, limits[0] / scale), limits[1] / scale)


@dataclass(frozen=True)
class CommandFrame:
    """PC -> PLC: wheel speed set point v [m/s], steering angle set point delta [rad], enable.

    `reserved` holds the flag bits other than ENABLE; the PC always sends 0 and the PLC
    refuses a frame where it is not (it exists so tests can build such a frame).
    """

    seq: int
    v: float
    delta: float
    enable: bool
    reserved: int = 0


def encode_command(cmd: CommandFrame) -> bytes:
    """The command frame of `cmd`; raises EncodeError for values a frame cannot carry."""
    if cmd.reserved & FLAG_ENABLE or not 0 <= cmd.reserved <= 0xFF:
        raise EncodeError(f'reserved flags 0x{cmd.reserved:X} overlap ENABLE or exceed a byte')
    payload = _COMMAND.pack(_fixed('v_d', cmd.v, SPEED_SCALE, INT16),
                            _fixed('delta_d', cmd.delta, ANGLE_SCALE, INT16),
                            (FLAG_ENABLE if cmd.enable else 0) | cmd.reserved)
    return encode_frame(TYPE_COMMAND, cmd.seq, payload)


def decode_command(frame: Frame) -> CommandFrame:
    """The command in a frame of type TYPE_COMMAND (checked by the parser)."""
    v, delta, flags = _COMMAND.unpack(frame.payload)
    return CommandFrame(frame.seq, v / SPEED_SCALE, delta / ANGLE_SCALE, bool(flags & FLAG_ENABLE),
                   flags & ~FLAG_ENABLE & 0xFF)


@dataclass(frozen=True)
class Feedback:
    """PLC -> PC, sent every FEEDBACK_PERIOD.

    v [m/s] is the wheel speed over the last PLC cycle, delta [rad] and delta_rate [rad/s] the
    steering; drive_count is the free-running (wrapping) drive encoder, steer_count the
    steering encoder (0 = straight ahead); crc_errors counts the PLC's receive CRC errors.
    """

    seq: int
    cmd_seq: int
    status: int
    fault: int
    reject: int
    v: float
    delta: float
    delta_rate: float
    drive_count: int
    steer_count: int
    crc_errors: int

    @property
    def enabled(self) -> bool:
        """The PLC drives: ENABLE is on and accepted."""
        return bool(self.status & _ENABLED)

    @property
    def estop(self) -> bool:
        """The emergency stop is pressed."""
        return bool(self.status & _ESTOP)

    @property
    def manual(self) -> bool:
        """The truck is in manual mode."""
        return bool(self.status & _MANUAL)

    @property
    def faulted(self) -> bool:
        """A drive fault is latched (see `fault`)."""
        return bool(self.status & _FAULT)

    @property
    def watchdog(self) -> bool:
        """The PLC watchdog tripped: no valid command frame for 200 ms."""
        return bool(self.status & _WATCHDOG)


def encode_feedback(fb: Feedback) -> bytes:
    """The feedback frame of `fb`; raises EncodeError for values a frame cannot carry."""
    payload = _FEEDBACK.pack(
        _integer('cmd_seq', fb.cmd_seq, (0, 0xFF)), _integer('status', fb.status, (0, 0xFF)),
        _integer('fault', fb.fault, (0, 0xFF)), _integer('reject', fb.reject, (0, 0xFF)),
        _fixed('v', fb.v, SPEED_SCALE, INT16), _fixed('delta', fb.delta, ANGLE_SCALE, INT16),
        _fixed('delta_rate', fb.delta_rate, RATE_SCALE, INT16),
        _integer('drive_count', fb.drive_count, INT32),
        _integer('steer_count', fb.steer_count, INT32),
        _integer('crc_errors', fb.crc_errors, (0, 0xFFFF)))
    return encode_frame(TYPE_FEEDBACK, fb.seq, payload)


def decode_feedback(frame: Frame) -> Feedback:
    """The Feedback in a frame of type TYPE_FEEDBACK (checked by the parser)."""
    (cmd_seq, status, fault, reject, v, delta, rate, drive, steer,
     crc_errors) = _FEEDBACK.unpack(frame.payload)
    return Feedback(frame.seq, cmd_seq, status, fault, reject, v / SPEED_SCALE,
                    delta / ANGLE_SCALE, rate / RATE_SCALE, drive, steer, crc_errors)


def wrap_int32(count: int) -> int:
    """A counter value as the 32-bit two's complement field carries it."""
    return (count + 2 ** 31) % 2 ** 32 - 2 ** 31


class FrameParser:
    """Finds frames in a byte stream (docs/plc-protocol.md, section 4.4).

    A header is SOF followed by a (LEN, TYPE) pair of an accepted type. A header whose CRC
    fails costs only its SOF byte: the search restarts at the next byte, so a frame that
    begins inside a corrupted or truncated one is still found. Counters: `frames`,
    `crc_errors` (header right, CRC wrong) and `garbage_bytes` (bytes skipped, SOFs of failed
    headers included).
    """

    def __init__(self, accept: Iterable[int]) -> None:
        self._sizes = {t: PAYLOAD_SIZES[t] for t in accept}
        self._buf = bytearray()
        self.frames = 0
        self.crc_errors = 0
        self.garbage_bytes = 0

    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes; return the complete frames found, in order."""
        buf = self._buf
        buf += data
        out: list[Frame] = []
        i = 0
        while True:
            j = buf.find(SOF, i)
            if j < 0:
                self.garbage_bytes += len(buf) - i
                i = len(buf)
                break
            self.garbage_bytes += j - i
            i = j
            if len(buf) - i < 3:
                break                                   # wait for LEN and TYPE
            size = self._sizes.get(buf[i + 2])
            if size is None or buf[i + 1] != size:
                self.garbage_bytes += 1
                i += 1
                continue
            end = i + HEADER_SIZE + size + CRC_SIZE
            if len(buf) < end:
                break                                   # wait for the rest of the frame
            if crc16_modbus(memoryview(buf)[i:end - CRC_SIZE]) != buf[end - 2] | buf[end - 1] << 8:
                self.crc_errors += 1
                self.garbage_bytes += 1
                i += 1
                continue
            out.append(Frame(buf[i + 2], buf[i + 3], bytes(buf[i + HEADER_SIZE:end - CRC_SIZE])))
            self.frames += 1
            i = end
        del buf[:i]
        return out

    def reset(self) -> None:
        """Drop a partial frame (after the port was re-opened)."""
        self._buf.clear()
