"""`PlcSession`: the PC end of the PLC link (docs/plc-protocol.md, section 6), no ROS.

One worker thread (`ports.worker.Worker`) owns the `SerialLink`: it sends the command frames
that `plc.commander.PcCommander` schedules, parses the feedback (`plc.protocol.FrameParser`),
re-opens a lost port with back-off and sends the last frame (zero speed, ENABLE off) when
stopped. Other threads only `submit` set points, `refuse` commands, `block` drive_command
(a foreign publisher) and take a `snapshot()` (`plc.snapshot.PlcSnapshot`); what they share
sits behind one lock. Results leave through callbacks: feedback as a
`core.drive_joints.DriveState`, and log lines, each event logged once. The node
`forklift_nav.nodes.plc_bridge` wires it to ROS; docs/plc_bridge.md is the reference.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
import math
import threading
import time
from typing import Any

from forklift_nav.core.drive_joints import (
    DriveJoints,
    DriveState,
    JointStateRefused,
    REFUSAL_KINDS,
)
from forklift_nav.core.health import FaultLog, LogLevel, LogLine, RateMeter
from forklift_nav.core.parameters import A_MAX, FAULT_DECELERATION
from forklift_nav.plc.commander import CountUnwrapper, Hold, PcCommander
from forklift_nav.plc.protocol import (
    code_name,
    CommandFrame,
    decode_feedback,
    encode_command,
    Fault,
    Feedback,
    FrameParser,
    Reject,
    TYPE_FEEDBACK,
)
from forklift_nav.plc.snapshot import PlcSnapshot
from forklift_nav.ports.serial_link import SerialLink
from forklift_nav.ports.worker import Worker

FeedbackOut = Callable[[DriveState, Feedback], None]

BACKOFF_INITIAL, BACKOFF_MAX = 0.1, 1.0   # [s] re-open delay, doubling (docs/plc_bridge.md)
MAX_SLEEP = 0.05        # [s] the worker's longest wait: feedback age and re-opening this often
LIMIT_SLACK = 1e-9      # float rounding of v = omega r_r must not refuse a v_max command
_NO_FEEDBACK = Feedback(0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0, 0, 0)   # "before the first frame"


@dataclass(frozen=True)
class BridgeConfig:
    """The runtime parameters, as one immutable snapshot the threads can share."""

    send_rate: float              # [Hz] fixed command-frame rate
    command_timeout: float        # [s] an older set point gives zero speed (PC-2)
    feedback_timeout: float       # [s] no feedback this long: the link is down (PC-8)
    v_max: float                  # [m/s] |v_d| beyond it is refused (PC-3)
    delta_max: float              # [rad] |delta_d| beyond it is refused (PC-3)
    joints: DriveJoints           # drive_command / drive_feedback names, r_r
    drive_counts_per_rev: float   # docs/plc-protocol.md, section 7
    steer_counts_per_rad: float
    a_max: float = float(A_MAX.default)           # [m/s^2] the re-arm ramp (PC-9)
    fault_deceleration: float = float(FAULT_DECELERATION.default)   # [m/s^2] blocked: stop

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> BridgeConfig:
        """From the node's parameter values (names of docs/plc_bridge.md, "Parameters")."""
        return cls(p['send_rate'], p['command_timeout'], p['feedback_timeout'],
                   p['limits.v_max'], p['limits.delta_max'], DriveJoints.from_params(p),
                   p['encoder.drive_counts_per_rev'], p['encoder.steer_counts_per_rad'],
                   p['limits.a_max'], p['limits.fault_deceleration'])


def check_limits(v: float, delta: float, config: BridgeConfig) -> None:
    """Raise `JointStateRefused` ('out_of_range') for a set point beyond the bridge's limits.

    PC-3 of docs/plc-protocol.md: such a set point is refused, never clipped.
    """
    if abs(v) > config.v_max + LIMIT_SLACK or abs(delta) > config.delta_max + LIMIT_SLACK:
        raise JointStateRefused('out_of_range', f'v_d {v:.4f} m/s (limit {config.v_max}), '
                                f'delta_d {delta:.4f} rad (limit {config.delta_max})')


class PlcSession:
    """The PLC link in a worker thread; see the module docstring. `start()`, then `stop()`.

    `on_feedback(state, feedback)` is called from the worker for every feedback frame, with
    the wheel angle unwrapped and scaled (docs/plc-protocol.md, section 7). `log(level,
    message)` gets 'error', 'warn' and 'info' lines. `clock` is read for every time the
    session uses: set-point and feedback ages, the send schedule, the re-open back-off.
    """

    def __init__(self, port: str, baudrate: int, config: BridgeConfig,
                 on_feedback: FeedbackOut, *, log: LogLine = lambda level, message: None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._config = config
        self._feedback_out = on_feedback
        self._log = log
        self._clock = clock
        self._faults = FaultLog()          # link and PLC events, logged once per episode
        self._refusals = FaultLog()        # drive_command refusals, logged once per kind
        self._link = SerialLink(port, baudrate, faults=self._faults,
                                backoff_initial=BACKOFF_INITIAL, backoff_max=BACKOFF_MAX,
                                clock=clock)
        self._parser = FrameParser([TYPE_FEEDBACK])
        self._unwrap = CountUnwrapper()
        self._worker = Worker(self._run, 'plc_link')
        # Worker only.
        self._opened_time: float | None = None
        self._port_down_logged = False
        self._last_hold = Hold.NONE        # under the lock (`block` sets it too)
        self._final_frame_sent = False
        # Shared, under the lock: written by the worker or `submit`/`refuse`, read by
        # `snapshot`.
        self._lock = threading.Lock()
        self._commander = PcCommander(1.0 / config.send_rate, config.command_timeout,
                                      config.a_max, config.fault_deceleration)
        self._accepted = 0
        self._refused = dict.fromkeys(REFUSAL_KINDS, 0)
        self._last_refusal = ''
        self._command_rate = RateMeter(clock=clock)
        self._frame_rate = RateMeter(clock=clock)
        self._feedback_rate = RateMeter(clock=clock)
        self._feedback: Feedback | None = None
        self._feedback_time: float | None = None
        self._seq_gaps = 0
        self._watchdog_trips = 0
        self._internal_errors = 0
        self._last_internal_error = ''
        self._crc_burst_trips = 0
        self._estops = 0
        self._steer_mismatch = 0.0
        self._reported = (0, 0, 0)         # crc errors, garbage bytes, refusals at `snapshot`

    # -- the other threads ----------------------------------------------------------------

    @property
    def config(self) -> BridgeConfig:
        """The parameters in use."""
        return self._config

    def configure(self, config: BridgeConfig) -> None:
        """Use new parameters from now on (the send period and timeout at once)."""
        self._config = config
        with self._lock:
            self._commander.set_timing(1.0 / config.send_rate, config.command_timeout)
            self._commander.set_limits(config.a_max, config.fault_deceleration)
        self._worker.wake()

    def start(self) -> None:
        """Start the worker: it opens the port and sends ENABLE off until a set point (PC-4)."""
        self._worker.start()

    def stop(self) -> bool:
        """Stop the worker, which sends zero speed with ENABLE off and closes the port (PC-7).

        Returns whether that last frame went out (not if the port was down).
        """
        self._worker.stop(timeout=2.0)
        return self._final_frame_sent

    def submit(self, v: float, delta: float) -> None:
        """A set point from drive_command (v_d [m/s], delta_d [rad]), sent at once.

        Beyond the limits it is refused (`check_limits`) and changes nothing.
        """
        now = self._clock()
        try:
            check_limits(v, delta, self._config)
        except JointStateRefused as refusal:
            self.refuse(refusal)
            return
        with self._lock:
            self._commander.submit(v, delta, now)
            self._accepted += 1
            self._command_rate.tick()
        self._worker.wake()

    def block(self, reason: str) -> None:
        """Stop taking drive_command for `reason` (a foreign publisher); '' lifts the block.

        Meanwhile the sent speed falls to zero at `fault_deceleration` (a controlled stop);
        after it ENABLE stays off until a zero-speed set point. Logged when it starts and
        when it clears, not in between.
        """
        with self._lock:
            started, cleared = self._commander.block(reason)
            if cleared:                 # its own line below, not a "PLC stop cleared" one
                self._last_hold = self._commander.hold
        if started:
            self._log('error', f'drive_command blocked: {reason}; stopping at '
                      f'{self._config.fault_deceleration:g} m/s^2')
        elif cleared:
            self._log('warn', 'drive_command block cleared: ENABLE stays off until a '
                      'zero-speed drive_command')

    def refuse(self, refusal: JointStateRefused) -> None:
        """Count a drive_command that is not used; the first of each kind is logged."""
        with self._lock:
            self._refused[refusal.kind] += 1
            self._last_refusal = f'{refusal.kind}: {refusal}'
        if self._refusals.record(refusal.kind, str(refusal)):
            self._log('warn', f'drive_command refused ({refusal.kind}): {refusal}. Further '
                      'refusals of this kind are counted in /diagnostics, not logged.')

    def snapshot(self, consume: bool = True) -> PlcSnapshot:
        """The state for /diagnostics, taken under the lock; call it once per report.

        It counts the CRC errors, garbage bytes and refusals since the previous call, and
        ends a CRC or garbage episode with none since then, so that the next one is logged.
        `consume=False` only looks (the watch for a change of level between reports).
        """
        now = self._clock()
        link, parser, commander = self._link, self._parser, self._commander
        with self._lock:
            refused = dict(self._refused)
            totals = (parser.crc_errors, parser.garbage_bytes, sum(refused.values()))
            new_crc, new_garbage, new_refused = (a - b for a, b in zip(totals, self._reported,
                                                                      strict=True))
            if consume:
                self._reported = totals
                for kind, new in (('crc', new_crc), ('garbage', new_garbage)):
                    if not new:
                        self._faults.clear(kind)
            fb_time = self._feedback_time
            return PlcSnapshot(
                port=link.port, baudrate=link.baudrate, connected=link.is_open,
                opens=link.opens, bytes_rx=link.bytes_rx, bytes_tx=link.bytes_tx,
                port_errors=self._faults.count('port'), last_error=link.last_error,
                command_frame_rate=self._frame_rate.rate(), feedback_frames=parser.frames,
                feedback_rate=self._feedback_rate.rate(),
                feedback_age=math.inf if fb_time is None else now - fb_time,
                feedback_down='feedback' in self._faults.active, seq_gaps=self._seq_gaps,
                crc_errors=totals[0], garbage_bytes=totals[1], new_crc_errors=new_crc,
                new_garbage_bytes=new_garbage, command_age=commander.age(now),
                command_timeout=self._config.command_timeout, stale=commander.stale(now),
                hold=commander.hold, command_rate=self._command_rate.rate(),
                accepted=self._accepted, refused=refused, new_refused=new_refused,
                last_refusal=self._last_refusal, sent=commander.last, feedback=self._feedback,
                watchdog_trips=self._watchdog_trips, crc_burst_trips=self._crc_burst_trips,
                estop_events=self._estops, steer_mismatch=self._steer_mismatch,
                internal_errors=self._internal_errors,
                last_internal_error=self._last_internal_error, blocked=commander.blocked,
                ramping=commander.ramping)

    # -- the worker: owns the serial port -------------------------------------------------

    def _run(self) -> None:
        while not self._worker.stopping:
            try:
                self._cycle()
            except Exception as exc:  # a bug must not end the link unreported
                self._internal_error(exc)
            else:
                self._faults.clear('internal')      # a later error is logged again
        self._send_final()

    def _internal_error(self, exc: Exception) -> None:
        """Report it, drop the port and hold ENABLE off until a zero-speed set point.

        The PLC's watchdog stops the truck meanwhile; after an error nobody understands, the
        truck waits to be told to stand still before it drives again (when in doubt, stop).
        """
        text = f'{type(exc).__name__}: {exc}'
        with self._lock:
            self._internal_errors += 1
            self._last_internal_error = text
            self._commander.hold = Hold.AWAIT_ZERO
        if self._faults.record('internal', text):
            self._log('error', f'PLC link worker error ({text}): port closed, ENABLE held off '
                               'until a zero-speed drive_command')
        self._link.close()
        self._worker.wait(BACKOFF_INITIAL)

    def _cycle(self) -> None:
        """One pass of the worker: (re-)open, send what is due, read, check the feedback."""
        link, worker = self._link, self._worker
        if not link.is_open and not self._open():
            link.wait_readable(MAX_SLEEP, worker.wake_fd)
            worker.drain()
            return
        now = self._clock()
        with self._lock:
            command = self._commander.next_command(now) \
                if now >= self._commander.due() else None
            due = self._commander.due()
        if command is not None:
            self._send(command)
            now = self._clock()
        deadline = min(due, now + MAX_SLEEP)
        if link.wait_readable(max(0.0, deadline - now), worker.wake_fd):
            data = link.read_available()
            if data:
                self._receive(data)
        now = self._clock()
        if now < deadline:                              # woken early: maybe by a new set point
            worker.drain()
        self._check_feedback_age(now)
        self._check_command_age(now)

    def _open(self) -> bool:
        link = self._link
        if not link.ensure_open():
            if not self._port_down_logged:
                self._port_down_logged = True
                self._log('error', f'PLC port down: {link.last_error}; re-opening with back-off')
            return False
        self._parser.reset()
        self._opened_time = self._clock()
        if self._port_down_logged:
            self._port_down_logged = False
            self._log('info', f'PLC port {link.port} re-opened')
        return True

    def _send(self, command: CommandFrame) -> None:
        if self._link.write(encode_command(command)):
            with self._lock:
                self._frame_rate.tick()

    def _send_final(self) -> None:
        """PC-7: one frame with zero speed and ENABLE off, then the port closes."""
        if self._link.is_open:
            with self._lock:
                command = self._commander.final_command()
            self._final_frame_sent = self._link.write(encode_command(command))
        self._link.close()
        if self._final_frame_sent:
            self._log('info', 'sent zero speed with ENABLE off; PLC port closed')
        else:
            self._log('warn', 'PLC port down at shutdown: no last frame sent; the PLC '
                      'watchdog stops the truck')

    def _receive(self, data: bytes) -> None:
        lines: list[tuple[LogLevel, str]] = []
        with self._lock:
            parser = self._parser
            crc, garbage = parser.crc_errors, parser.garbage_bytes
            frames = parser.feed(data)
            if parser.crc_errors > crc and self._faults.record(
                    'crc', f'{parser.crc_errors} feedback CRC errors'):
                lines.append(('warn', 'CRC errors on the PLC feedback; resynchronising'))
            if parser.garbage_bytes > garbage and self._faults.record(
                    'garbage', f'{parser.garbage_bytes} bytes skipped'):
                lines.append(('warn', 'garbage bytes on the PLC link; resynchronising'))
        self._emit(lines)
        for frame in frames:
            self._feedback_frame(decode_feedback(frame))

    def _feedback_frame(self, fb: Feedback) -> None:
        now = self._clock()
        cfg = self._config
        lines: list[tuple[LogLevel, str]] = []
        with self._lock:
            previous = self._feedback
            changed = previous is None or (fb.status, fb.fault, fb.reject) != (
                previous.status, previous.fault, previous.reject)
            if changed:
                self._commander.observe(fb)             # a function of these three bytes
            self._commander.measure(fb.v)               # where a re-arm ramp starts (PC-9)
            hold = self._commander.hold
            self._feedback, self._feedback_time = fb, now
            self._feedback_rate.tick()
            if previous is not None:
                self._seq_gaps += (fb.seq - previous.seq - 1) & 0xFF
            self._steer_mismatch = fb.steer_count / cfg.steer_counts_per_rad - fb.delta
            if self._faults.clear('feedback'):
                lines.append(('info', 'PLC feedback resumed'))
            if changed or hold is not self._last_hold:
                lines += self._plc_events(previous or _NO_FEEDBACK, fb, hold)
        wheel_angle = 2.0 * math.pi * self._unwrap.update(fb.drive_count) \
            / cfg.drive_counts_per_rev
        self._feedback_out(DriveState(fb.v, fb.delta, fb.delta_rate, wheel_angle), fb)
        self._emit(lines)

    def _plc_events(self, was: Feedback, fb: Feedback,
                    hold: Hold) -> list[tuple[LogLevel, str]]:
        """One log line per PLC state change; counts the trips (under the lock)."""
        lines: list[tuple[LogLevel, str]] = []
        if fb.watchdog and not was.watchdog:
            self._watchdog_trips += 1
            lines.append(('error', 'PLC watchdog tripped: no valid command frame for 200 ms'))
        if fb.fault == Fault.CRC_BURST and was.fault != Fault.CRC_BURST:
            self._crc_burst_trips += 1
        if fb.estop and not was.estop:
            self._estops += 1
            lines.append(('error', 'PLC reports EMERGENCY STOP'))
        if fb.manual != was.manual:
            lines.append(('warn', f'PLC {"in" if fb.manual else "left"} manual mode'))
        if fb.fault != was.fault:
            if fb.fault == Fault.NONE:
                lines.append(('info', 'PLC fault cleared'))
            elif fb.fault not in (Fault.WATCHDOG, Fault.ESTOP):     # those have a line above
                lines.append(('error', f'PLC fault: {code_name(Fault, fb.fault)}'))
        if fb.reject and self._faults.record('reject', code_name(Reject, fb.reject)):
            lines.append(('error', f'PLC refused command frame: {code_name(Reject, fb.reject)} '
                          '(the limits of the bridge and the PLC differ)'))
        elif not fb.reject:
            self._faults.clear('reject')
        if hold is not self._last_hold:
            self._last_hold = hold
            lines.append(('warn', {
                Hold.NONE: 'PLC re-armed: ENABLE on',
                Hold.LINK_TRIP: 'PLC link trip: ENABLE off until the PLC clears its latch',
                Hold.STOP: 'PLC stop (e-stop, manual mode or fault): ENABLE off',
                Hold.AWAIT_ZERO: 'PLC stop cleared: ENABLE stays off until a zero-speed '
                                 'drive_command arrives'}[hold]))
        return lines

    def _check_feedback_age(self, now: float) -> None:
        since = self._feedback_time if self._feedback_time is not None else self._opened_time
        timeout = self._config.feedback_timeout
        if (since is not None and self._link.is_open and now - since > timeout
                and self._faults.record('feedback', f'no feedback for {now - since:.2f} s')):
            self._log('error', f'no feedback from the PLC for {timeout} s')

    def _check_command_age(self, now: float) -> None:
        """A stale drive_command (the commander went silent) is logged once, and its end."""
        with self._lock:
            stale, age = self._commander.stale(now), self._commander.age(now)
        if stale and self._faults.record('stale', f'drive_command {age:.2f} s old'):
            self._log('error', f'no drive_command for {self._config.command_timeout:g} s: '
                      'sending zero speed (the commander is silent)')
        elif not stale and self._faults.clear('stale'):
            self._log('info', 'drive_command again')

    def _emit(self, lines: list[tuple[LogLevel, str]]) -> None:
        """Log outside the lock: a slow logger must not hold up `submit`."""
        for level, message in lines:
            self._log(level, message)
