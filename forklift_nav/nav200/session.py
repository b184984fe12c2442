"""`Nav200Session`: the NAV200 polling loop, no ROS.

A `Worker` thread (`forklift_nav.ports.worker`) owns the serial link, brings the device into
positioning mode, polls one request at a time at `rate`, checks every reply and turns a good
fix into the truck's O_b pose (`nav200.fix_checks` refuses repeats and impossible fixes). A
failed position request is retried; only `failures_before_reinit` failures in a row run the
positioning setup again (Player's sicknav200.cc re-initialises after every failure, which a
single corrupted reply should not cost). Setup replies get `setup_timeout` (the device is slow
to change mode: Player waits 5 s for every reply, nav200.h `ReadFromNav200(timeout_usec =
5000000)`; the Java driver 10 s). Faults are counted in a `FaultLog` and announced once per
episode. All its timing reads its injected `clock`, so a test can move time; `snapshot()`
gives `forklift_nav.nav200.diagnostics` what it reports. The node
`forklift_nav.nodes.nav200_driver` wires it to ROS; docs/nav200_driver.md has the rules.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math
import time
from typing import NamedTuple

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.health import LogLine, RateMeter
from forklift_nav.nav200 import CorruptFrame, Position, Telegram
from forklift_nav.nav200.driver_config import DriverConfig
from forklift_nav.nav200.fix_checks import fix_variances, FixChecks, REPEAT
from forklift_nav.nav200.session_snapshot import SessionSnapshot
from forklift_nav.ports.serial_link import SerialLink
from forklift_nav.ports.worker import Worker

# A fault kind is announced at most this often, so a flapping link cannot flood the log.
LOG_INTERVAL = 10.0


class BodyVelocity(NamedTuple):
    """The truck's velocity at O_b in its own frame (m/s, rad/s) and when it was measured."""

    vx: float
    vy: float
    omega: float
    received: float  # on the session's clock


@dataclass(frozen=True)
class Fix:
    """One accepted fix: the truck's O_b pose, what the device said and the arrival stamp."""

    pose: Pose2D
    position: Position
    stamp: object  # whatever the session's stamp clock returns (an rclpy Time in the node)
    variances: tuple[float, float]  # of x and y [m^2] and of yaw [rad^2] (`fix_variances`)


class _Reply(NamedTuple):
    kind: str  # 'ok', 'error', 'timeout', 'bcc', 'parity', 'port', 'stopped'
    telegram: Telegram | None = None
    stamp: object = None

    @property
    def frame(self) -> Telegram:
        """The telegram of an 'ok' or 'error' reply, the kinds that carry one."""
        if self.telegram is None:
            raise ValueError(f'a {self.kind!r} reply carries no telegram')
        return self.telegram


def drive_to_body_velocity(v: float, steering: float,
                           wheelbase: float) -> tuple[float, float, float]:
    """O_b velocity (vx, vy, omega) of the truck from its steered drive wheel.

    The drive wheel sits `wheelbase` BEHIND O_b (the load-wheel axle midpoint, which cannot
    slip sideways) and runs at the ground speed v [m/s] along itself, steered by `steering`
    rad (REP-103, positive left), so vx = v cos(steering), vy = 0 and
    omega = -(v / wheelbase) sin(steering).
    """
    return v * math.cos(steering), 0.0, -(v / wheelbase) * math.sin(steering)


class Nav200Session:
    """The NAV200 polling loop in a worker thread; see the module docstring.

    `on_fix` is called (from the worker) with each fix good enough to publish. `stamp_clock`
    is read right after the read that completed a reply. `log(level, message)` gets
    'warn'/'info' lines. `clock` (monotonic seconds) times the poll schedule, the reply
    timeouts, the fix and feedback ages and the log throttling; the link has its own for the
    re-open back-off (`SerialLink`).
    """

    DISCONNECTED, INITIALISING, POSITIONING = 'disconnected', 'initialising', 'positioning'

    def __init__(self, link: SerialLink, config: DriverConfig, on_fix: Callable[[Fix], None],
                 *, stamp_clock: Callable[[], object] = time.time,
                 log: LogLine = lambda level, message: None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._link = link
        self._faults = link.faults
        self._config = config
        self._on_fix = on_fix
        self._stamp_clock = stamp_clock
        self._log = log
        self._clock = clock
        self._worker = Worker(self._run, 'nav200-session')
        self._parser = nav200.StreamParser()
        self._announced: set[str] = set()
        self._last_warned: dict[str, float] = {}
        self._next_tick = 0.0
        self._setup: tuple[int, int] | None = None  # the device's setup; None: set it up
        self._reinit_pending = False  # the next setup is a re-initialisation after failures
        self._checks = FixChecks()
        self._state = self.DISCONNECTED
        self._version = ''
        self._rate = RateMeter(window=2.0, clock=clock)
        self._polls = 0
        self._fixes = 0
        self._invalid_fixes = 0
        self._low_quality_fixes = 0
        self._unexpected_replies = 0
        self._flushed_bytes = 0
        self._speed_requests = 0
        self._consecutive_failures = 0
        self._poll_failures = 0  # failed position requests since the last good one or setup
        self._retries = 0
        self._reinits = 0
        self._parity_errors = 0
        self._repeated_fixes = 0
        self._implausible_fixes = 0
        self._last_position: Position | None = None
        self._last_device_error = ''
        self._last_speed_sent: tuple[float, float, float | None] | None = None
        self._feedback: BodyVelocity | None = None
        self._feedback_messages = 0

    # -- control, from any thread ---------------------------------------------------------

    def start(self) -> None:
        """Start the worker thread."""
        self._worker.start()

    def stop(self) -> None:
        """Stop the worker and close the port (for good: a session does not restart)."""
        self._worker.stop()
        self._link.close()

    @property
    def config(self) -> DriverConfig:
        """The settings in use."""
        return self._config

    def reconfigure(self, config: DriverConfig) -> None:
        """Use `config` from the next poll slot; a new `setup` is given to the device first."""
        self._config = config

    def submit_feedback(self, vx: float, vy: float, omega: float) -> None:
        """The truck's measured O_b velocity (m/s, rad/s, truck frame), measured now."""
        self._feedback = BodyVelocity(vx, vy, omega, self._clock())
        self._feedback_messages += 1
        self._faults.clear('feedback')

    def reject_feedback(self, reason: str) -> None:
        """Count a feedback message that could not be used (it starts a 'feedback' episode)."""
        self._faults.record('feedback', reason)

    def snapshot(self) -> SessionSnapshot:
        """The state and counters for diagnostics, read now, ages from one clock reading.

        The worker keeps running meanwhile, so two counters may be one poll apart.
        """
        now = self._clock()
        link, faults, feedback = self._link, self._faults, self._feedback
        return SessionSnapshot(
            state=self._state, version=self._version, polls=self._polls,
            frames_ok=self._parser.frames, timeouts=faults.count('timeout'),
            bcc_errors=self._parser.bcc_errors, device_errors=faults.count('device_error'),
            last_device_error=self._last_device_error,
            unexpected_replies=self._unexpected_replies,
            discarded_bytes=self._parser.discarded + self._flushed_bytes,
            consecutive_failures=self._consecutive_failures, retries=self._retries,
            reinits=self._reinits, parity_check=link.parity_check,
            line_errors=link.line_errors, parity_errors=self._parity_errors,
            fixes=self._fixes, invalid_fixes=self._invalid_fixes,
            low_quality_fixes=self._low_quality_fixes, repeated_fixes=self._repeated_fixes,
            implausible_fixes=self._implausible_fixes,
            expected_rate=self._config.expected_rate,
            last_position=self._last_position,
            last_fix_age=None if self._checks.last is None else now - self._checks.last[2],
            rate=self._rate.rate(), rate_window=self._rate.window,
            rate_events=self._rate.total, connected=link.is_open, bytes_rx=link.bytes_rx,
            bytes_tx=link.bytes_tx, opens=link.opens, last_error=link.last_error,
            port_errors=faults.count('port'), feedback_messages=self._feedback_messages,
            feedback_age=None if feedback is None else now - feedback.received,
            feedback_errors=faults.count('feedback'), speed_requests=self._speed_requests,
            last_speed_sent=self._last_speed_sent)

    # -- loop, in the worker --------------------------------------------------------------

    def _run(self) -> None:
        while not self._worker.stopping:
            try:
                self._cycle()
            except Exception as exc:  # a bug here must not silently end the driver's output
                self._faults.record('internal', f'{type(exc).__name__}: {exc}')
                self._link.close()
                self._worker.wait(1.0)

    def _cycle(self) -> None:
        """One poll slot: (re-)open, (re-)initialise if needed, then one position request."""
        if not self._link.is_open:
            self._state, self._setup, self._reinit_pending = self.DISCONNECTED, None, False
            if not self._link.ensure_open():
                self._announce()
                self._worker.wait(0.05)
                return
            self._version = ''
        if not self._wait_tick(1.0 / self._config.rate):
            return
        # Read after the wait, so that a config set meanwhile is the one set up and polled.
        config = self._config
        if self._setup != config.setup:
            self._state, self._poll_failures = self.INITIALISING, 0
            if self._reinit_pending:
                self._reinits += 1
                self._reinit_pending = False
            self._setup = config.setup if self._initialise(config) else None
        if self._setup is not None:
            self._state = self.POSITIONING
            self._poll(config)
        self._announce()

    def _wait_tick(self, period: float) -> bool:
        """Wait for the next poll slot; False if stopped. A late slot restarts the schedule.

        The slot has come when the clock says so: it is read again after each wait, since an
        injected clock need not run at the pace of the wait (a test's stands still).
        """
        while (delay := self._next_tick - self._clock()) > 0.0:
            if self._worker.wait(delay):
                return False
        now = self._clock()
        late = now - self._next_tick >= period
        self._next_tick = now + period if late else self._next_tick + period
        return not self._worker.stopping

    def _initialise(self, config: DriverConfig) -> bool:
        """Standby first (the safe rule), version once per open, then positioning and layer."""
        if not self._expect(nav200.standby(), config):
            return False
        if not self._version:
            self._version = self._query_version(config)
        return (self._expect(nav200.positioning(config.sliding_mean), config)
                and self._expect(nav200.select_layer(config.layer), config))

    def _query_version(self, config: DriverConfig) -> str:
        """'a.b.c text' from SV and ST; informational, so a failure here is not fatal."""
        parts = []
        reply = self._transact(nav200.version_number(), config.setup_timeout)
        if reply.kind == 'ok':
            parts.append('.'.join(map(str, nav200.decode_version_number(reply.frame))))
        reply = self._transact(nav200.version_string(), config.setup_timeout)
        if reply.kind == 'ok':
            parts.append(nav200.decode_version_string(reply.frame).strip())
        return ' '.join(parts) or 'unknown'

    def _expect(self, request: Telegram, config: DriverConfig) -> bool:
        reply = self._transact(request, config.setup_timeout)
        if reply.kind != 'ok':
            self._failed(request, reply, config.setup_timeout)
            if reply.kind != 'stopped':
                self._reinit_pending = True
            return False
        return True

    def _poll(self, config: DriverConfig) -> None:
        request = self._position_request(config)
        reply = self._transact(request, config.timeout)
        if reply.kind == 'stopped':
            return
        if self._poll_failures:
            self._retries += 1
        self._polls += 1
        if reply.kind != 'ok':
            self._failed(request, reply, config.timeout)
            self._poll_failures += 1
            if self._poll_failures >= config.failures_before_reinit:
                self._setup, self._reinit_pending = None, True
            elif reply.kind == 'timeout':
                self._resynchronise(config)
            return
        self._consecutive_failures = self._poll_failures = 0
        for kind in ('timeout', 'bcc', 'parity', 'device_error', 'internal'):
            self._faults.clear(kind)
        position = nav200.decode_position(reply.frame)
        self._last_position = position
        if not position.is_valid:
            self._invalid_fixes += 1
            self._faults.record('no_fix', f'device has no valid fix (quality {position.quality})')
            return
        if position.quality < config.min_quality:
            self._low_quality_fixes += 1
            self._faults.record('low_quality', f'fix quality {position.quality} is below '
                                               f'min_quality {config.min_quality}')
            return
        self._faults.clear('no_fix')
        self._faults.clear('low_quality')
        pose, now = nav200.truck_pose(position.pose, config.mount), self._clock()
        problem = self._checks.problem(position, pose, now, config.limits)
        if problem == REPEAT:
            self._repeated_fixes += 1
            return
        if problem is not None:
            self._implausible_fixes += 1
            self._faults.record('implausible', f'fix refused ({problem}): O_b at '
                                f'({pose.x:.3f}, {pose.y:.3f}, {pose.theta:.3f})')
            return
        self._faults.clear('implausible')
        self._checks.accept(position, pose, now)
        self._fixes += 1
        self._rate.tick()
        variances = fix_variances(position.quality, config.stddev_xy, config.stddev_yaw,
                                  config.mount)
        self._on_fix(Fix(pose, position, reply.stamp, variances))

    def _resynchronise(self, config: DriverConfig) -> None:
        """After a timeout, make sure no late position reply is still on its way.

        The retry asks the same as the request that timed out, so that request's late answer
        would pass for the retry's (the flush before each request cannot drop what is yet to
        come). The device answers in order, so once the echo of a `PL` (the layer already
        selected: harmless in positioning mode) is in, any late reply came before it and was
        dropped as unexpected. If even that fails, the setup is run again.
        """
        self._expect(nav200.select_layer(config.layer), config)

    def _position_request(self, config: DriverConfig) -> Telegram:
        """PP, or the configured speed telegram while fresh feedback is there."""
        if not config.use_speed_input:
            return nav200.get_position()
        body = self._feedback
        if body is None or self._clock() - body.received > config.feedback_timeout:
            return nav200.get_position()
        omega: float | None      # None: the Pv telegram sends no turn rate
        vx, vy, omega = nav200.scanner_velocity(body.vx, body.vy, body.omega, config.mount)
        try:
            if config.speed_telegram == 'Pv':
                request = nav200.get_position_with_speed(vx, vy)
                omega = None
            elif config.speed_telegram == 'Pw':
                request = nav200.get_position_with_speed(vx, vy, omega,
                                                         omega_scale=config.omega_scale)
            else:
                # PV wants the layer frame: rotate by the scanner's heading from the last
                # published fix, and only while it is as fresh as the feedback has to be.
                last = self._checks.last
                if last is None or self._clock() - last[2] > config.feedback_timeout:
                    return nav200.get_position()
                vx, vy = nav200.rotate(vx, vy, last[0].theta)
                request = nav200.get_position_with_speed(vx, vy, omega, absolute=True,
                                                         omega_scale=config.omega_scale)
        except nav200.ProtocolError as exc:
            self._faults.record('feedback', f'speed not sent: {exc}')
            return nav200.get_position()
        self._speed_requests += 1
        self._last_speed_sent = (vx, vy, omega)
        return request

    def _transact(self, request: Telegram, timeout: float) -> _Reply:
        """Send one request and wait for its reply (or an error telegram) up to `timeout`."""
        # A late reply to an earlier request must never pass for the answer to this one.
        self._flushed_bytes += len(self._link.read_available())
        self._parser.reset()
        if not self._link.write(request.encode()):
            return _Reply('port')
        expected = nav200.reply_code(request.code)
        expected_length = nav200.REPLY_LENGTHS.get(expected)
        line_errors = self._link.line_errors
        deadline = self._clock() + timeout
        while not self._worker.stopping:
            remaining = deadline - self._clock()
            if remaining <= 0.0:
                return _Reply('timeout')
            # The wake descriptor ends the wait at once when the session is stopped.
            readable = self._link.wait_readable(min(remaining, 0.1), self._worker.wake_fd)
            data = self._link.read_available() if readable else b''
            if not self._link.is_open:
                return _Reply('port')
            if self._link.line_errors != line_errors:
                # A byte came with a parity error: it is dropped, and nothing framed from
                # this reply can be trusted (two flipped bits can pass the XOR BCC).
                self._parity_errors += 1
                self._faults.record('parity', f'{self._link.line_errors - line_errors} '
                                    f'byte(s) with a parity error in the reply to '
                                    f'{request.code}')
                return _Reply('parity')
            if not data:
                continue
            stamp = self._stamp_clock()
            for item in self._parser.feed(data):
                if isinstance(item, CorruptFrame):
                    self._faults.record('bcc', f'bad BCC in {item.raw.hex(" ")}')
                    # Header and length of the awaited reply (or of an error telegram): this
                    # was it, corrupted; no point waiting for the timeout.
                    if ((item.code == expected and len(item.raw) == expected_length)
                            or (chr(item.raw[3]) == 'E' and len(item.raw) == 9)):
                        return _Reply('bcc')
                elif nav200.is_error(item) and len(item.data) == 4:
                    return _Reply('error', item, stamp)
                elif nav200.is_reply_to(request, item):
                    return _Reply('ok', item, stamp)
                else:
                    self._unexpected_replies += 1
        return _Reply('stopped')

    def _failed(self, request: Telegram, reply: _Reply, timeout: float) -> None:
        """Account for a failed request (the caller decides between retry and a new setup)."""
        if reply.kind == 'stopped':
            return
        if request.code not in nav200.POSITION_REQUESTS:
            self._setup = None
        self._consecutive_failures += 1
        if reply.kind == 'timeout':
            self._faults.record('timeout', f'no reply to {request.code} within '
                                           f'{timeout:g} s')
        elif reply.kind == 'error':
            error = nav200.decode_error(reply.frame)
            self._last_device_error = error.describe()
            self._faults.record('device_error', self._last_device_error)
        # 'bcc' was recorded per frame, 'parity' in `_transact` and 'port' by the link.

    def _announce(self) -> None:
        """Log each fault episode once when it starts and once when it ends."""
        now = self._clock()
        active = dict(list(self._faults.active.items()))
        for kind, message in active.items():
            if kind in self._announced:
                continue
            if now - self._last_warned.get(kind, -math.inf) >= LOG_INTERVAL:
                self._last_warned[kind] = now
                self._announced.add(kind)
                self._log('warn', f'{kind}: {message} (further ones are counted in '
                                  '/diagnostics)')
        for kind in sorted(self._announced - active.keys()):
            self._announced.discard(kind)
            self._log('info', f'{kind}: recovered')
