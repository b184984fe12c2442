"""SICK NAV200 requests and replies: what each telegram means, in SI units.

Plain Python: no ROS and no serial I/O, so the driver, the emulator and the tests share it.
The protocol facts come from three public drivers (summarised in `docs/nav200-protocol.md`);
there is no SICK manual behind them, so every reading the sources leave open is marked
*uncertain* here. Integers are little-endian; positions are int32 mm and headings a 16-bit
binary angle (65536 counts per turn). Everything this module hands out is SI (metres, radians,
m/s, rad/s); the conversion happens here, at the edge. The framing is `nav200.telegram`.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import struct

from forklift_nav.core.geometry import Pose2D, wrap_angle
from forklift_nav.nav200.telegram import letter_byte, MIN_LENGTH, ProtocolError, Telegram

ANGLE_COUNTS_PER_RAD = 32768.0 / math.pi
# Turn-rate input of Pw/PV, counts per rad/s. Player, the Java driver and early Robotnik use the
# heading unit per second (32768/pi); a later Robotnik commit uses 360/pi without saying why.
# *Uncertain*: the best-supported reading is the default, the driver keeps it a parameter.
OMEGA_COUNTS_PER_RAD_S = 32768.0 / math.pi

# Quality byte: 0..100 is a fix; -1 and -2 mean "no valid position" (which is which is not
# documented); anything else is not a fix either.
QUALITY_MAX = 100
QUALITY_NO_FIX = -1

_INT16 = (-32768, 32767)
_INT32 = (-(2 ** 31), 2 ** 31 - 1)


# ---------------------------------------------------------------------------------------------
# Unit conversions at the edge

def _check(value: int, bounds: tuple[int, int], what: str) -> int:
    if not bounds[0] <= value <= bounds[1]:
        raise ProtocolError(f'{what} = {value} does not fit in [{bounds[0]}, {bounds[1]}]')
    return value


def _to_int(value: float, scale: float, bounds: tuple[int, int], what: str) -> int:
    if not math.isfinite(value):
        raise ProtocolError(f'{what} must be finite, not {value}')
    return _check(round(value * scale), bounds, what)


def metres_to_mm(value: float, what: str = 'position') -> int:
    """Metres to the int32 millimetres of a position field."""
    return _to_int(value, 1000.0, _INT32, f'{what} (mm)')


def angle_to_counts(angle: float) -> int:
    """Radians to the 16-bit binary angle (0..65535, 0x4000 = 90 deg)."""
    if not math.isfinite(angle):
        raise ProtocolError(f'angle must be finite, not {angle}')
    return round(wrap_angle(angle) * ANGLE_COUNTS_PER_RAD) & 0xFFFF


def counts_to_angle(counts: int) -> float:
    """The 16-bit binary angle to radians in [-pi, pi) (read as signed, like Player)."""
    signed = counts - 0x10000 if counts & 0x8000 else counts
    return signed / ANGLE_COUNTS_PER_RAD


# ---------------------------------------------------------------------------------------------
# Requests the driver sends

def standby() -> Telegram:
    """``SA``: enter standby (reply: the same telegram)."""
    return Telegram('S', 'A')


def positioning(sliding_mean: int = 0) -> Telegram:
    """``PA``, or ``PN`` with a sliding-mean depth of 1..255 (both answered by ``PA``)."""
    if sliding_mean == 0:
        return Telegram('P', 'A')
    return Telegram('P', 'N', bytes((_check(sliding_mean, (1, 255), 'sliding mean'),)))


def get_position() -> Telegram:
    """``PP``: position request, the device estimates its own speed."""
    return Telegram('P', 'P')


def get_position_with_speed(vx: float, vy: float, omega: float | None = None, *,
                            absolute: bool = False,
                            omega_scale: float = OMEGA_COUNTS_PER_RAD_S) -> Telegram:
    """Position request that also gives the device the vehicle's speed (all answered by ``PP``).

    ``Pv``: vx, vy in the scanner's own frame (no `omega`). ``Pw``: the same plus the turn rate.
    ``PV`` (`absolute`): vx, vy in the layer (world) frame plus the turn rate. Speeds in m/s and
    rad/s; on the wire int16 mm/s and int16 ``omega * omega_scale``.
    """
    if absolute and omega is None:
        raise ProtocolError('PV needs a turn rate')
    data = struct.pack('<hh', _to_int(vx, 1000.0, _INT16, 'vx (mm/s)'),
                       _to_int(vy, 1000.0, _INT16, 'vy (mm/s)'))
    if omega is None:
        return Telegram('P', 'v', data)
    data += struct.pack('<h', _to_int(omega, omega_scale, _INT16, 'omega (counts)'))
    return Telegram('P', 'V' if absolute else 'w', data)


def select_layer(layer: int) -> Telegram:
    """``PL``: use the reflectors of one layer (reply: echo)."""
    return Telegram('P', 'L', bytes((_check(layer, (0, 255), 'layer'),)))


def set_pose(layer: int, x: float, y: float, theta: float) -> Telegram:
    """``PM``: select a layer and tell the device where it is (m, rad; reply: echo)."""
    return Telegram('P', 'M', struct.pack(
        '<BiiH', _check(layer, (0, 255), 'layer'), metres_to_mm(x, 'x'), metres_to_mm(y, 'y'),
        angle_to_counts(theta)))


def version_number() -> Telegram:
    """``SV``: three version bytes (standby mode)."""
    return Telegram('S', 'V')


def version_string() -> Telegram:
    """``ST``: version text (standby mode)."""
    return Telegram('S', 'T')


# What each request is answered with, where it is not the request's own code.
_REPLY_CODES = {'PN': 'PA', 'Pv': 'PP', 'Pw': 'PP', 'PV': 'PP', 'RS': 'RG', 'MM': 'MS',
                'MN': 'MS'}
# Reply lengths Player checks exactly; codes absent here have a variable length.
REPLY_LENGTHS = {'SA': 5, 'PA': 5, 'MA': 5, 'UA': 5, 'DA': 5, 'TA': 5, 'PP': 17, 'PL': 6,
                 'PM': 16, 'PO': 13, 'PC': 6, 'SV': 8, 'SS': 7, 'RG': 7}
POSITION_REQUESTS = frozenset({'PP', 'Pv', 'Pw', 'PV'})


def reply_code(request_code: str) -> str:
    """MODE+FUNC of the normal reply to a request (``'PN'`` -> ``'PA'``, ``'Pw'`` -> ``'PP'``)."""
    return _REPLY_CODES.get(request_code, request_code)


def is_reply_to(request: Telegram, reply: Telegram) -> bool:
    """True when `reply` is the normal answer to `request`: code, length and echoed data."""
    code = reply_code(request.code)
    if reply.code != code:
        return False
    length = REPLY_LENGTHS.get(code)
    if length is not None and len(reply.data) + MIN_LENGTH != length:
        return False
    if request.code in ('PL', 'PM', 'PO', 'PC'):
        return reply.data == request.data
    return True


def is_error(telegram: Telegram) -> bool:
    """Error telegrams are told apart by FUNC ``'E'`` alone (their MODE byte is undocumented)."""
    return telegram.func == 'E'


# ---------------------------------------------------------------------------------------------
# Replies

@dataclass(frozen=True)
class Position:
    """A position reply in SI units: the scanner head's pose in the layer frame."""

    x: float
    y: float
    theta: float
    quality: int
    reflectors: int

    @property
    def is_valid(self) -> bool:
        """A fix at all: quality 0..100 (-1 and -2 are the device's "no position" codes)."""
        return 0 <= self.quality <= QUALITY_MAX

    @property
    def pose(self) -> Pose2D:
        """x, y, theta as a `Pose2D`."""
        return Pose2D(self.x, self.y, self.theta)


def position_reply(position: Position) -> Telegram:
    """The ``PP`` reply for a position (emulator side)."""
    return Telegram('P', 'P', struct.pack(
        '<iiHbB', metres_to_mm(position.x, 'x'), metres_to_mm(position.y, 'y'),
        angle_to_counts(position.theta), _check(position.quality, (-128, 127), 'quality'),
        _check(position.reflectors, (0, 255), 'reflectors')))


def decode_position(telegram: Telegram) -> Position:
    """Decode a ``PP`` reply (12 data bytes)."""
    if telegram.code != 'PP' or len(telegram.data) != 12:
        raise ProtocolError(f'not a position reply: {telegram}')
    x, y, heading, quality, reflectors = struct.unpack('<iiHbB', telegram.data)
    return Position(x / 1000.0, y / 1000.0, counts_to_angle(heading), quality, reflectors)


@dataclass(frozen=True)
class SpeedInput:
    """The speed given with a ``Pv``/``Pw``/``PV`` request, in m/s and rad/s."""

    vx: float
    vy: float
    omega: float | None
    absolute: bool


def decode_speed(telegram: Telegram, omega_scale: float = OMEGA_COUNTS_PER_RAD_S) -> SpeedInput:
    """Decode the data of a ``Pv`` (4 bytes), ``Pw`` or ``PV`` (6 bytes) request."""
    sizes = {'Pv': 4, 'Pw': 6, 'PV': 6}
    if sizes.get(telegram.code) != len(telegram.data):
        raise ProtocolError(f'not a speed request: {telegram}')
    vx, vy = struct.unpack_from('<hh', telegram.data)
    omega = None
    if telegram.code != 'Pv':
        omega = struct.unpack_from('<h', telegram.data, 4)[0] / omega_scale
    return SpeedInput(vx / 1000.0, vy / 1000.0, omega, telegram.code == 'PV')


@dataclass(frozen=True)
class LayerPose:
    """The layer and scanner pose of a ``PM`` request or its echo."""

    layer: int
    x: float
    y: float
    theta: float


def decode_set_pose(telegram: Telegram) -> LayerPose:
    """Decode the 11 data bytes of ``PM``."""
    if telegram.code != 'PM' or len(telegram.data) != 11:
        raise ProtocolError(f'not a PM telegram: {telegram}')
    layer, x, y, heading = struct.unpack('<BiiH', telegram.data)
    return LayerPose(layer, x / 1000.0, y / 1000.0, counts_to_angle(heading))


def decode_layer(telegram: Telegram) -> int:
    """Decode the layer of ``PL`` (request or echo)."""
    if telegram.code != 'PL' or len(telegram.data) != 1:
        raise ProtocolError(f'not a PL telegram: {telegram}')
    return telegram.data[0]


def decode_sliding_mean(telegram: Telegram) -> int:
    """The depth of a ``PN`` request (0 for ``PA``)."""
    if telegram.code == 'PA' and not telegram.data:
        return 0
    if telegram.code != 'PN' or len(telegram.data) != 1:
        raise ProtocolError(f'not a PA/PN telegram: {telegram}')
    return telegram.data[0]


def decode_version_number(telegram: Telegram) -> tuple[int, int, int]:
    """The three ``SV`` bytes (their meaning is *uncertain*; shown as a.b.c)."""
    if telegram.code != 'SV' or len(telegram.data) != 3:
        raise ProtocolError(f'not a version reply: {telegram}')
    return telegram.data[0], telegram.data[1], telegram.data[2]


def decode_version_string(telegram: Telegram) -> str:
    """The ``ST`` text (no terminator assumed; non-ASCII bytes shown escaped)."""
    if telegram.code != 'ST':
        raise ProtocolError(f'not a version text reply: {telegram}')
    return telegram.data.decode('ascii', errors='backslashreplace')


# Error telegram code tables (Player and the Java driver agree).
ERROR_CLASSES = {
    1: 'user software error (content of the host telegram)', 2: 'transputer',
    3: 'link between TPU and sensor head', 4: 'spurious distance measurement',
    5: 'spurious angle/rotation measurement', 6: 'link to the reflector memory (EEPROM)',
    7: 'link between host and TPU (RS-232 interface)',
}
ERROR_GROUPS = {
    1: 'input/output, telegram traffic', 2: 'standby mode', 3: 'reference reflectors',
    4: 'download mode', 5: 'upload mode', 6: 'mapping mode', 7: 'positioning mode',
    8: 'test mode', 9: 'navigation in general',
}
ERROR_SPECS = {
    1: 'unknown command', 2: 'command not implemented', 3: 'wrong command',
    4: 'reflector not available', 5: 'wrong reflector number', 6: 'wrong data block',
    7: 'input not possible', 8: 'invalid layer', 9: 'no reflectors in layer',
    10: 'all reflectors transferred', 11: 'communication error',
    12: 'error initialising reference reflectors',
    13: 'wrong radii when entering the effective range', 14: 'flash EPROM not working',
    15: 'wrong reflector radius',
}


@dataclass(frozen=True)
class DeviceError:
    """An error telegram: the FUNC of the failed command and the three code bytes."""

    mode: str
    function: str
    error_class: int
    group: int
    spec: int

    def describe(self) -> str:
        """The codes in words, e.g. ``'PP failed: positioning mode: wrong command (...)'``."""
        def word(table: dict[int, str], code: int) -> str:
            return table.get(code, f'code {code}')
        return (f'{self.mode}{self.function} failed: {word(ERROR_GROUPS, self.group)}: '
                f'{word(ERROR_SPECS, self.spec)} '
                f'(class {self.error_class}: {word(ERROR_CLASSES, self.error_class)})')

    def __str__(self) -> str:
        return self.describe()


def error_reply(mode: str, function: str, error_class: int, group: int, spec: int) -> Telegram:
    """An error telegram (emulator side). The MODE byte is a guess: the request's MODE."""
    return Telegram(mode, 'E', bytes((letter_byte(function, 'F0'),
                                      _check(error_class, (0, 255), 'F1'),
                                      _check(group, (0, 255), 'F2'),
                                      _check(spec, (0, 255), 'F3'))))


def decode_error(telegram: Telegram) -> DeviceError:
    """Decode an error telegram (FUNC ``'E'``, 4 data bytes)."""
    if not is_error(telegram) or len(telegram.data) != 4:
        raise ProtocolError(f'not an error telegram: {telegram}')
    f0, f1, f2, f3 = telegram.data
    return DeviceError(telegram.mode, chr(f0), f1, f2, f3)
