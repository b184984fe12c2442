"""The PC side of the PLC link: what the PC sends and when (docs/plc-protocol.md, section 6).

Pure Python, no ROS and no I/O: `PcCommander` holds the set point, the send schedule, the
ENABLE re-arm rules, the re-arm ramp (PC-9) and the controlled stop of a blocked command
source; `CountUnwrapper` turns the wrapping drive count into a running total.
"""
from __future__ import annotations

import enum
import math

from forklift_nav.core.limits import slew
from forklift_nav.core.parameters import A_MAX, FAULT_DECELERATION
from forklift_nav.plc.protocol import (
    COMMAND_PERIOD,
    CommandFrame,
    Feedback,
    LINK_FAULTS,
    MIN_COMMAND_GAP,
    wrap_int32,
)
from forklift_nav.plc.ramp import ramp_toward, stop_start

# A set point older than LATE of the timeout (0.18 s at 0.3 s: the controller's 8 Hz commands
# come every 0.125 s) starts the controlled stop at once, before the timeout zeroes it: a
# NAV200 unplugged just after a fix would otherwise leave the truck at full speed until the
# controller's stale-pose timeout. A set point that comes meanwhile ramps back at a_max.
LATE = 0.6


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
    slower than the period adds no frames. A set point older than LATE of `timeout` starts a
    controlled stop (v falls at `fault_deceleration`); one older than `timeout` is replaced by
    zero speed with the last steering angle. After a PLC trip it sends ENABLE off until the PLC
    reports the latch cleared; after an e-stop, manual mode or drive fault it waits, in
    addition, for a set point with zero speed, so that resetting a stop never restarts the
    truck by itself.

    Speed (PC-9): whenever it goes from sending zero speed or ENABLE off back to following a
    set point, the v it sends starts at the measured wheel speed (`measure`) and rises at
    `a_max` until it meets the set point, which from then on passes unchanged. While `blocked`
    (a foreign drive_command source, `block`) it stops the truck under control: v falls to
    zero at `fault_deceleration`, and once unblocked it waits for a zero-speed set point.
    All times are monotonic seconds supplied by the caller; speeds in m/s.
    """

    def __init__(self, period: float = COMMAND_PERIOD, timeout: float = 0.3,
                 a_max: float = float(A_MAX.default),
                 fault_deceleration: float = float(FAULT_DECELERATION.default)) -> None:
        self.period = period
        self.timeout = timeout
        self.a_max = a_max
        self.fault_deceleration = fault_deceleration
        self.hold = Hold.NONE
        self.blocked = ''                   # why drive_command is not taken ('' = it is)
        self.ramping = False                # the v sent is the re-arm ramp, not the set point
        self._rearm = True                  # the next following frame starts a ramp (PC-9)
        self._measured = 0.0                # [m/s] wheel speed of the last feedback frame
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

    def set_limits(self, a_max: float, fault_deceleration: float) -> None:
        """Change the re-arm ramp's rate and the controlled stop's deceleration [m/s^2]."""
        self.a_max, self.fault_deceleration = a_max, fault_deceleration

    def measure(self, v: float) -> None:
        """The wheel speed of a feedback frame: where a re-arm ramp starts."""
        self._measured = v

    def block(self, reason: str) -> tuple[bool, bool]:
        """Block drive_command for `reason` ('' unblocks); (started, cleared).

        Clearing holds ENABLE off until a zero-speed set point, as after a stop: the truck
        must never restart by itself when the foreign source goes away.
        """
        started, cleared = bool(reason) and not self.blocked, bool(self.blocked) and not reason
        self.blocked = reason
        if cleared and self.hold in (Hold.NONE, Hold.LINK_TRIP):
            self.hold = Hold.AWAIT_ZERO
        return started, cleared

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
        following = fresh and enable and not self.blocked
        v = self._speed(now, following) if enable else 0.0
        if not following:                               # zero speed or ENABLE off: the
            self._rearm, self.ramping = True, False     # next following frame ramps again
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

    def _speed(self, now: float, following: bool) -> float:
        """The v of a frame with ENABLE on: the set point, ramped or stopped (see the class)."""
        sent = self.last.v if self.last is not None and self.last.enable else 0.0
        # Real time since the last frame, at most one period: after a stall of the worker
        # the ramp goes on from where it was instead of jumping.
        dt = min(max(0.0, now - self._last_sent), self.period)
        if self.blocked:                                # a controlled stop, not a step
            return slew(stop_start(sent, self._measured), 0.0, self.fault_deceleration * dt)
        if not following:
            return 0.0                                  # stale: zero speed (PC-2)
        if self.age(now) > LATE * self.timeout:         # late: brake, ramp back when it comes
            self.ramping = True
            return slew(stop_start(sent, self._measured), 0.0, self.fault_deceleration * dt)
        if self._rearm:                                 # PC-9: start where the wheel is
            self._rearm = False
            v = ramp_toward(self._measured, self._v, 0.0)
        elif self.ramping:
            v = ramp_toward(sent, self._v, self.a_max * dt)
        else:
            return self._v                              # met: the controller's own limits
        self.ramping = v != self._v
        return v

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


