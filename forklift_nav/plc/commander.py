"""The PC side of the PLC link: what the PC sends and when (docs/plc-protocol.md, section 6).

Pure Python, no ROS and no I/O: `PcCommander` holds the set point, the send schedule and the
ENABLE re-arm rules; `CountUnwrapper` turns the wrapping drive count into a running total.
"""
from __future__ import annotations

import enum
import math

from forklift_nav.plc.protocol import (
    COMMAND_PERIOD,
    CommandFrame,
    Feedback,
    LINK_FAULTS,
    MIN_COMMAND_GAP,
    wrap_int32,
)


class Hold(enum.Enum):
    """Why the PC keeps ENABLE off although it has a set point (docs section 6)."""

    NONE = 'none'
    LINK_TRIP = 'link trip'             # a watchdog / CRC-burst trip: re-arm automatically
    STOP = 'stop'                       # e-stop, manual mode or a drive fault is active
    AWAIT_ZERO = 'await zero speed'     # the stop has cleared; needs a v_d = 0 command


class PcCommander:
    """What the PC sends and when, under the PC-side rules of docs/plc-protocol.md (section 6).

    Frames go out every `period`; a new set point goes out at once (such immediate frames at
    most one per MIN_COMMAND_GAP) and the period restarts from it, so a command stream that is
    slower than the period adds no frames. A set point older than `timeout` is replaced by zero
    speed with the
    last steering angle. After a PLC trip it sends ENABLE off until the PLC reports the latch
    cleared; after an e-stop, manual mode or drive fault it waits, in addition, for a set point
    with zero speed, so that resetting a stop never restarts the truck by itself.
    All times are monotonic seconds supplied by the caller.
    """

    def __init__(self, period: float = COMMAND_PERIOD, timeout: float = 0.3) -> None:
        self.period = period
        self.timeout = timeout
        self.hold = Hold.NONE
        self._v = 0.0
        self._delta = 0.0
        self._t_set: float | None = None
        self._seq = 0xFF
        self._last_sent = -math.inf
        self._last_immediate = -math.inf
        self._immediate = False
        self._due = -math.inf
        self.last: CommandFrame | None = None

    def set_timing(self, period: float, timeout: float) -> None:
        """Change the send period and the set-point timeout."""
        self.period, self.timeout = period, timeout
        self._due = min(self._due, self._last_sent + period)

    def submit(self, v: float, delta: float, now: float) -> None:
        """A new, already validated set point."""
        self._v, self._delta, self._t_set = v, delta, now
        if self.hold is Hold.AWAIT_ZERO and v == 0.0:
            self.hold = Hold.NONE
        # Only immediate frames count for the gap: waiting after a periodic frame would delay
        # a set point by up to MIN_COMMAND_GAP whenever the two rates happen to line up.
        self._due = min(self._due, max(now, self._last_immediate + MIN_COMMAND_GAP))
        self._immediate = True

    def observe(self, fb: Feedback) -> None:
        """Follow the PLC's state for the re-arm rules."""
        link_trip = fb.watchdog or fb.fault in LINK_FAULTS
        stop = fb.estop or fb.manual or (fb.faulted and fb.fault not in LINK_FAULTS)
        if stop:
            self.hold = Hold.STOP
        elif self.hold is Hold.STOP:
            # The PLC keeps a latch until it sees ENABLE off; this rule only asks for zero.
            self.hold = Hold.AWAIT_ZERO
        elif link_trip and self.hold is Hold.NONE:
            self.hold = Hold.LINK_TRIP
        elif self.hold is Hold.LINK_TRIP and not link_trip and not fb.faulted:
            self.hold = Hold.NONE

    def age(self, now: float) -> float:
        """Seconds since the last set point (inf if there was none)."""
        return math.inf if self._t_set is None else now - self._t_set

    def stale(self, now: float) -> bool:
        """True when a set point was received but is older than the timeout."""
        return self._t_set is not None and now - self._t_set > self.timeout

    def due(self) -> float:
        """When the next frame is due."""
        return self._due

    def next_command(self, now: float) -> CommandFrame:
        """The frame to send now; advances the sequence number and the schedule."""
        fresh = self._t_set is not None and now - self._t_set <= self.timeout
        enable = self._t_set is not None and self.hold is Hold.NONE
        v = self._v if fresh and enable else 0.0
        self._seq = (self._seq + 1) & 0xFF
        self.last = CommandFrame(self._seq, v, self._delta, enable)
        self._last_sent = now
        if self._immediate:
            self._immediate = False
            self._last_immediate = now
            base = now                                  # the period restarts here
        elif now - self._due < self.period:
            base = self._due                            # on the grid: waking late does not
        else:                                           # stretch the period; after a stall,
            base = now                                  # a new grid rather than a burst
        self._due = base + self.period
        return self.last

    def final_command(self) -> CommandFrame:
        """The last frame before the port closes: zero speed, ENABLE off."""
        self._seq = (self._seq + 1) & 0xFF
        self.last = CommandFrame(self._seq, 0.0, self._delta, False)
        return self.last


class CountUnwrapper:
    """Turns the wrapping 32-bit drive count into a running total."""

    def __init__(self) -> None:
        self.total: int | None = None
        self._last = 0

    def update(self, count: int) -> int:
        """Add the change since the last count (shortest way round); return the total."""
        if self.total is None:
            self.total = count
        else:
            self.total += wrap_int32(count - self._last)
        self._last = count
        return self.total


