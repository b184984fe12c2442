"""Decoding the byte stream of a tty that marks parity errors (termios INPCK with PARMRK).

With INPCK and PARMRK set (and IGNPAR, ISTRIP clear) the Linux line discipline delivers a
byte received with a parity or framing error as the three bytes ``FF 00 x`` and a break as
``FF 00 00``; a genuine 0xFF data byte is doubled to ``FF FF`` so that the marks stay
unambiguous (termios(3), "PARMRK"). `ParityMarkDecoder` undoes that: it returns the good data
and counts the errored bytes, which it drops, so a frame that lost one can never pass as
intact. An escape cut between two reads is held back until the next one.
"""
from __future__ import annotations

MARK = 0xFF


class ParityMarkDecoder:
    """Feeds raw reads, returns clean data; `errors` counts the bytes dropped as errored."""

    def __init__(self) -> None:
        self._held = b''
        self.errors = 0

    def feed(self, raw: bytes) -> bytes:
        """The data bytes of `raw` (and of a held escape), without the marked ones."""
        data = self._held + raw
        self._held = b''
        out = bytearray()
        i, n = 0, len(data)
        while i < n:
            byte = data[i]
            if byte != MARK:
                out.append(byte)
                i += 1
                continue
            if i + 1 >= n:
                break                                   # FF at the end: wait for what follows
            if data[i + 1] == MARK:
                out.append(MARK)                        # FF FF: a real 0xFF
                i += 2
            elif data[i + 1] == 0:
                if i + 2 >= n:
                    break                               # FF 00 at the end: the byte follows
                self.errors += 1                        # FF 00 x: x arrived with an error
                i += 3
            else:
                # Not a PARMRK sequence (cannot happen on a marking tty): keep the bytes.
                out.append(MARK)
                i += 1
        self._held = data[i:]
        return bytes(out)

    def reset(self) -> None:
        """Forget a held escape (the port was closed)."""
        self._held = b''
