"""NAV200 telegrams on the wire: framing, the BCC and a stream parser that survives garbage.

Telegram, both directions, no byte stuffing::

    STX(0x02) LEN MODE FUNC DATA... BCC

LEN counts every byte (STX to BCC, so 5..255) and BCC is the XOR of all bytes before it, which
makes the XOR of a whole telegram zero. What the telegrams mean is `nav200.codec`.
"""
from __future__ import annotations

from dataclasses import dataclass

STX = 0x02


MIN_LENGTH = 5  # STX LEN MODE FUNC BCC


MAX_LENGTH = 255  # LEN is one byte


MAX_DATA = MAX_LENGTH - MIN_LENGTH


class ProtocolError(ValueError):
    """A telegram or value that does not fit the NAV200 protocol."""


def bcc(data: bytes | bytearray) -> int:
    """The block check character: XOR of all bytes given."""
    value = 0
    for byte in data:
        value ^= byte
    return value


def letter_byte(value: str, what: str) -> int:
    """The byte of a MODE or FUNC letter; `ProtocolError` unless it is one byte."""
    # Any single byte (latin-1), so that whatever came off the wire can be encoded again.
    if len(value) != 1 or ord(value) > 0xFF:
        raise ProtocolError(f'{what} must be one character of one byte, not {value!r}')
    return ord(value)


@dataclass(frozen=True)
class Telegram:
    """One well-formed telegram: MODE and FUNC letters plus the data bytes."""

    mode: str
    func: str
    data: bytes = b''

    @property
    def code(self) -> str:
        """MODE and FUNC together, e.g. ``'PP'`` (case matters: ``'Pv'`` is not ``'PV'``)."""
        return self.mode + self.func

    def encode(self) -> bytes:
        """The bytes on the wire, BCC included."""
        if len(self.data) > MAX_DATA:
            raise ProtocolError(f'{len(self.data)} data bytes, at most {MAX_DATA} fit')
        body = bytes((STX, len(self.data) + MIN_LENGTH, letter_byte(self.mode, 'MODE'),
                      letter_byte(self.func, 'FUNC'))) + bytes(self.data)
        return body + bytes((bcc(body),))

    @classmethod
    def decode(cls, raw: bytes) -> Telegram:
        """Parse exactly one telegram; raise `ProtocolError` if the bytes are not one."""
        if len(raw) < MIN_LENGTH or raw[0] != STX:
            raise ProtocolError(f'not a telegram: {raw.hex(" ")}')
        if raw[1] != len(raw):
            raise ProtocolError(f'LEN byte says {raw[1]} but {len(raw)} bytes were given')
        if bcc(raw) != 0:
            raise ProtocolError(f'bad BCC in {raw.hex(" ")}')
        # latin-1 maps every byte to one character, so any MODE/FUNC survives a round trip.
        return cls(chr(raw[2]), chr(raw[3]), bytes(raw[4:-1]))


@dataclass(frozen=True)
class CorruptFrame:
    """A candidate telegram (STX, plausible LEN, all LEN bytes there) whose BCC did not check."""

    raw: bytes

    @property
    def code(self) -> str:
        """The MODE and FUNC bytes it claims (not to be trusted)."""
        return chr(self.raw[2]) + chr(self.raw[3])


_UPPER = frozenset(range(ord('A'), ord('Z') + 1))


_LETTERS = _UPPER | frozenset(range(ord('a'), ord('z') + 1))


def _plausible(raw: bytes | bytearray) -> bool:
    """MODE and FUNC bytes of a real telegram (see `StreamParser`)."""
    return raw[3] in _LETTERS and (raw[2] in _UPPER or raw[3] == ord('E'))


class StreamParser:
    """Cuts a byte stream into telegrams by LEN and BCC; survives garbage and split reads.

    STX alone cannot frame (0x02 occurs in data), so every 0x02 is a *candidate*: its LEN must
    be 5..255 and the XOR over LEN bytes zero. A failed candidate drops one byte and the scan
    goes on (resynchronisation by trial framing). While a candidate still waits for bytes, a
    complete valid telegram further on wins: otherwise a stray ``02 F0`` in garbage would hide
    the real reply behind it until 240 more bytes came.

    An XOR check passes one random candidate in 256, so a frame must also look like a NAV200
    telegram: FUNC an ASCII letter and MODE an upper-case letter. The MODE byte of error
    telegrams is undocumented, so with FUNC ``'E'`` any MODE is accepted. Implausible frames
    count as discarded bytes, not as BCC errors.
    """

    def __init__(self, max_buffer: int = 4 * MAX_LENGTH) -> None:
        self.max_buffer = max_buffer
        self._buffer = bytearray()
        self.frames = 0
        self.bcc_errors = 0
        self.discarded = 0

    @property
    def pending(self) -> int:
        """Bytes buffered but not yet framed."""
        return len(self._buffer)

    def reset(self) -> None:
        """Forget buffered bytes (counted as discarded); the counters keep running."""
        self.discarded += len(self._buffer)
        self._buffer.clear()

    def feed(self, data: bytes) -> list[Telegram | CorruptFrame]:
        """Add bytes; return the telegrams (and BCC failures) completed by them, in order."""
        self._buffer += data
        if len(self._buffer) > self.max_buffer:
            excess = len(self._buffer) - self.max_buffer
            del self._buffer[:excess]
            self.discarded += excess
        out: list[Telegram | CorruptFrame] = []
        buf = self._buffer
        while buf:
            start = buf.find(STX)
            if start < 0:
                self._drop(len(buf))
                break
            self._drop(start)
            if len(buf) < 2:
                break
            length = buf[1]
            if length < MIN_LENGTH:
                self._drop(1)
                continue
            if len(buf) < length:
                later = self._complete_later()
                if later is None:
                    break
                self._drop(later)
                continue
            raw = bytes(buf[:length])
            if bcc(raw) != 0:
                self.bcc_errors += 1
                out.append(CorruptFrame(raw))
                self._drop(1)
                continue
            if not _plausible(raw):
                self._drop(1)
                continue
            del buf[:length]
            self.frames += 1
            out.append(Telegram.decode(raw))
        return out

    def _complete_later(self) -> int | None:
        """Offset of the first complete, valid telegram after the buffer's first byte."""
        buf = self._buffer
        index = buf.find(STX, 1)
        while index >= 0 and index + MIN_LENGTH <= len(buf):
            length = buf[index + 1]
            if (length >= MIN_LENGTH and index + length <= len(buf)
                    and bcc(buf[index:index + length]) == 0
                    and _plausible(buf[index:index + length])):
                return index
            index = buf.find(STX, index + 1)
        return None

    def _drop(self, count: int) -> None:
        if count:
            del self._buffer[:count]
            self.discarded += count


