"""`PlcSnapshot`: the PLC link's state at one moment, for /diagnostics. No ROS, no I/O.

`plc.session.PlcSession.snapshot()` takes it under the session's lock; `plc.diagnostics`
turns it into the bridge's three statuses.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from forklift_nav.plc.commander import Hold
from forklift_nav.plc.protocol import CommandFrame, Feedback


@dataclass(frozen=True)
class PlcSnapshot:
    """The session's state at one moment, for `plc.diagnostics` (docs/plc_bridge.md).

    Ages are seconds on the session's clock (inf: never); `new_*` count since the previous
    snapshot.
    """

    port: str
    baudrate: int
    connected: bool
    opens: int
    bytes_rx: int
    bytes_tx: int
    port_errors: int
    last_error: str
    command_frame_rate: float
    feedback_frames: int
    feedback_rate: float
    feedback_age: float
    feedback_down: bool           # no feedback for feedback_timeout while the port is open
    seq_gaps: int                 # feedback frames lost, from the PLC's SEQ
    crc_errors: int
    garbage_bytes: int
    new_crc_errors: int
    new_garbage_bytes: int
    command_age: float
    command_timeout: float
    stale: bool
    hold: Hold
    command_rate: float
    accepted: int
    refused: Mapping[str, int]    # by kind of REFUSAL_KINDS
    new_refused: int
    last_refusal: str
    sent: CommandFrame | None     # the last command frame
    feedback: Feedback | None     # the last feedback frame
    watchdog_trips: int
    crc_burst_trips: int
    estop_events: int
    steer_mismatch: float         # [rad] steer_count / steer_counts_per_rad - delta
    internal_errors: int = 0      # worker errors (each closes the port, holds ENABLE off)
    last_internal_error: str = ''
    blocked: str = ''             # why drive_command is not taken ('' = it is)
    ramping: bool = False         # the sent v is the re-arm ramp (PC-9), not the set point
