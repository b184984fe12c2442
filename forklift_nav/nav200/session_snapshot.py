"""`SessionSnapshot`: the NAV200 session's state and counters at one moment, for diagnostics."""
from __future__ import annotations

from dataclasses import dataclass

from forklift_nav.nav200.codec import Position


@dataclass(frozen=True)
class SessionSnapshot:
    """What `/diagnostics` needs, read at one moment; ages in s on the session's clock."""

    state: str  # Nav200Session.DISCONNECTED, INITIALISING or POSITIONING
    version: str  # 'a.b.c text' from SV/ST, '' until queried on this port opening
    polls: int  # position requests sent
    frames_ok: int  # frames with a good BCC
    timeouts: int
    bcc_errors: int
    device_errors: int  # error telegrams
    last_device_error: str
    unexpected_replies: int
    discarded_bytes: int  # not part of a good frame, or stale before a request
    consecutive_failures: int
    retries: int  # position requests sent again after a failed one, without a new setup
    reinits: int  # positioning setups run again after failures
    parity_check: str  # how the link checks received parity
    line_errors: int  # bytes received with a parity or framing error
    parity_errors: int  # replies refused for such bytes
    fixes: int  # published
    invalid_fixes: int
    low_quality_fixes: int
    repeated_fixes: int  # the previous fix answered again: not published
    implausible_fixes: int  # outside the workspace, or a jump the truck cannot make
    expected_rate: float  # what the device can give: min(rate, 1 / scan_period)
    last_position: Position | None  # the last position reply, valid or not
    last_fix_age: float | None  # since the last published fix; None before the first
    rate: float  # published fixes per second over `rate_window`
    rate_window: float
    rate_events: int
    # the serial link
    connected: bool
    bytes_rx: int
    bytes_tx: int
    opens: int
    last_error: str
    port_errors: int
    # the speed input
    feedback_messages: int
    feedback_age: float | None  # None before the first feedback
    feedback_errors: int  # feedback refused, or a speed that could not be sent
    speed_requests: int
    last_speed_sent: tuple[float, float, float | None] | None  # (vx, vy, omega) as sent
