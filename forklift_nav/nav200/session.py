"""`Nav200Session`: the NAV200 polling loop, no ROS.

A worker thread owns the serial link, brings the device into positioning mode (again after
any failure), polls one request at a time at `rate`, checks every reply and turns a good fix
into the truck's O_b pose. Faults are counted in a `FaultLog` and announced once per episode.
The node `forklift_nav.nodes.nav200_driver` wires it to ROS.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math
import threading
import time
from typing import NamedTuple

from forklift_nav import nav200
from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.health import RateMeter
from forklift_nav.nav200 import CorruptFrame, Position, Telegram
from forklift_nav.ports.serial_link import SerialLink

SPEED_TELEGRAMS = ('Pv', 'Pw', 'PV')


NO_MOUNT = Pose2D(0.0, 0.0, 0.0)


# A fault kind is announced at most this often, so a flapping link cannot flood the log.
LOG_INTERVAL = 10.0


# The link status turns from WARN to ERROR after this many failed requests in a row.
FAILURES_FOR_ERROR = 3


@dataclass(frozen=True)
class DriverConfig:
    """What the session needs from the parameters; replaced as a whole when one changes."""

    rate: float = 10.0
    timeout: float = 0.5
    min_quality: int = 50
    layer: int = 0
    sliding_mean: int = 0
    mount: Pose2D = NO_MOUNT
    use_speed_input: bool = False
    speed_telegram: str = 'Pw'
    omega_scale: float = nav200.OMEGA_COUNTS_PER_RAD_S
    feedback_timeout: float = 0.5


class BodyVelocity(NamedTuple):
    """The truck's velocity at O_b in its own frame (m/s, rad/s) and when it was measured."""

    vx: float
    vy: float
    omega: float
    received: float  # time.monotonic()


@dataclass(frozen=True)
class Fix:
    """One accepted fix: the truck's O_b pose, what the device said and the arrival stamp."""

    pose: Pose2D
    position: Position
    stamp: object  # whatever the session's stamp clock returns (an rclpy Time in the node)


class _Reply(NamedTuple):
    kind: str  # 'ok', 'error', 'timeout', 'bcc', 'port', 'stopped'
    telegram: Telegram | None = None
    stamp: object = None


def drive_to_body_velocity(wheel_speed: float, steering: float, wheel_radius: float,
                           wheelbase: float) -> tuple[float, float, float]:
    """O_b velocity (vx, vy, omega) of the truck from its steered drive wheel.

    The drive wheel sits `wheelbase` BEHIND O_b (the load-wheel axle midpoint, which cannot
    slip sideways) and turns at `wheel_speed` rad/s, steered by `steering` rad (REP-103,
    positive left). Its ground speed is v = wheel_speed * wheel_radius along the wheel, so
    vx = v cos(steering), vy = 0 and omega = -(v / wheelbase) sin(steering).
    """
    v = wheel_speed * wheel_radius
    return v * math.cos(steering), 0.0, -(v / wheelbase) * math.sin(steering)


class Nav200Session:
    """The NAV200 polling loop in a worker thread; see the module docstring.

    `on_fix` is called (from the worker) with each fix good enough to publish. `stamp_clock`
    is read right after the read that completed a reply. `speed_source` returns the latest
    measured `BodyVelocity` (or None). `log(level, message)` gets 'warn'/'info' lines.
    """

    DISCONNECTED, INITIALISING, POSITIONING = 'disconnected', 'initialising', 'positioning'

    def __init__(self, link: SerialLink, config: DriverConfig, on_fix: Callable[[Fix], None],
                 *, stamp_clock: Callable[[], object] = time.time,
                 speed_source: Callable[[], BodyVelocity | None] = lambda: None,
                 log: Callable[[str, str], None] = lambda level, message: None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.link = link
        self.faults = link.faults
        self.config = config
        self._on_fix = on_fix
        self._stamp_clock = stamp_clock
        self._speed_source = speed_source
        self._log = log
        self._clock = clock
        self._parser = nav200.StreamParser()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._announced: set[str] = set()
        self._last_warned: dict[str, float] = {}
        self._next_tick = 0.0
        self._reinit = False
        self.state = self.DISCONNECTED
        self.initialised = False
        self.version = ''
        self.rate = RateMeter(window=2.0, clock=clock)
        self.polls = 0
        self.fixes = 0
        self.invalid_fixes = 0
        self.low_quality_fixes = 0
        self.unexpected_replies = 0
        self.flushed_bytes = 0
        self.speed_requests = 0
        self.consecutive_failures = 0
        self.last_position: Position | None = None  # the last reply, valid or not
        self.last_fix: Position | None = None  # the last published fix
        self.last_fix_time: float | None = None
        self.last_device_error = ''
        self.last_speed_sent: tuple[float, float, float | None] | None = None

    # -- thread ---------------------------------------------------------------------------

    def start(self) -> None:
        """Start the worker thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name='nav200-session',
                                            daemon=True)
            self._thread.start()

    def stop(self) -> None:
        """Stop the worker and close the port."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.link.close()

    def request_reinit(self) -> None:
        """Re-run the positioning setup before the next poll (e.g. the layer changed)."""
        self._reinit = True

    # -- counters for diagnostics ---------------------------------------------------------

    @property
    def timeouts(self) -> int:
        """Requests that got no valid reply in time."""
        return self.faults.count('timeout')

    @property
    def bcc_errors(self) -> int:
        """Frames that failed the BCC check."""
        return self._parser.bcc_errors

    @property
    def device_errors(self) -> int:
        """Error telegrams received."""
        return self.faults.count('device_error')

    @property
    def frames_ok(self) -> int:
        """Frames with a good BCC."""
        return self._parser.frames

    @property
    def discarded_bytes(self) -> int:
        """Bytes that were not part of a good frame, or arrived before a request (stale)."""
        return self._parser.discarded + self.flushed_bytes

    # -- loop -----------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._cycle()
            except Exception as exc:  # a bug here must not silently end the driver's output
                self.faults.record('internal', f'{type(exc).__name__}: {exc}')
                self.link.close()
                self._stop.wait(1.0)

    def _cycle(self) -> None:
        """One poll slot: (re-)open, (re-)initialise if needed, then one position request."""
        config = self.config
        if not self.link.is_open:
            self.state, self.initialised = self.DISCONNECTED, False
            if not self.link.ensure_open():
                self._announce()
                self._stop.wait(0.05)
                return
            self.version = ''
        if not self._wait_tick(1.0 / config.rate):
            return
        if self._reinit or not self.initialised:
            self._reinit = False
            self.state = self.INITIALISING
            self.initialised = self._initialise(config)
        if self.initialised:
            self.state = self.POSITIONING
            self._poll(config)
        self._announce()

    def _wait_tick(self, period: float) -> bool:
        """Wait for the next poll slot; False if stopped. A late slot restarts the schedule."""
        delay = self._next_tick - self._clock()
        if delay > 0.0 and self._stop.wait(delay):
            return False
        now = self._clock()
        late = now - self._next_tick >= period
        self._next_tick = now + period if late else self._next_tick + period
        return not self._stop.is_set()

    def _initialise(self, config: DriverConfig) -> bool:
        """Standby first (the safe rule), version once per open, then positioning and layer."""
        if not self._expect(nav200.standby(), config):
            return False
        if not self.version:
            self.version = self._query_version(config)
        return (self._expect(nav200.positioning(config.sliding_mean), config)
                and self._expect(nav200.select_layer(config.layer), config))

    def _query_version(self, config: DriverConfig) -> str:
        """'a.b.c text' from SV and ST; informational, so a failure here is not fatal."""
        parts = []
        reply = self._transact(nav200.version_number(), config.timeout)
        if reply.kind == 'ok':
            parts.append('.'.join(map(str, nav200.decode_version_number(reply.telegram))))
        reply = self._transact(nav200.version_string(), config.timeout)
        if reply.kind == 'ok':
            parts.append(nav200.decode_version_string(reply.telegram).strip())
        return ' '.join(parts) or 'unknown'

    def _expect(self, request: Telegram, config: DriverConfig) -> bool:
        reply = self._transact(request, config.timeout)
        if reply.kind != 'ok':
            self._failed(request, reply, config)
            return False
        return True

    def _poll(self, config: DriverConfig) -> None:
        request = self._position_request(config)
        reply = self._transact(request, config.timeout)
        self.polls += 1
        if reply.kind != 'ok':
            self._failed(request, reply, config)
            return
        self.consecutive_failures = 0
        for kind in ('timeout', 'bcc', 'device_error', 'internal'):
            self.faults.clear(kind)
        position = nav200.decode_position(reply.telegram)
        self.last_position = position
        if not position.is_valid:
            self.invalid_fixes += 1
            self.faults.record('no_fix', f'device has no valid fix (quality {position.quality})')
            return
        if position.quality < config.min_quality:
            self.low_quality_fixes += 1
            self.faults.record('low_quality', f'fix quality {position.quality} is below '
                                              f'min_quality {config.min_quality}')
            return
        self.faults.clear('no_fix')
        self.faults.clear('low_quality')
        self.fixes += 1
        self.rate.tick()
        self.last_fix, self.last_fix_time = position, self._clock()
        self._on_fix(Fix(nav200.truck_pose(position.pose, config.mount), position, reply.stamp))

    def _position_request(self, config: DriverConfig) -> Telegram:
        """PP, or the configured speed telegram while fresh feedback is there."""
        if not config.use_speed_input:
            return nav200.get_position()
        body = self._speed_source()
        if body is None or self._clock() - body.received > config.feedback_timeout:
            return nav200.get_position()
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
                last = self.last_fix
                if (last is None or self.last_fix_time is None
                        or self._clock() - self.last_fix_time > config.feedback_timeout):
                    return nav200.get_position()
                vx, vy = nav200.rotate(vx, vy, last.theta)
                request = nav200.get_position_with_speed(vx, vy, omega, absolute=True,
                                                         omega_scale=config.omega_scale)
        except nav200.ProtocolError as exc:
            self.faults.record('feedback', f'speed not sent: {exc}')
            return nav200.get_position()
        self.speed_requests += 1
        self.last_speed_sent = (vx, vy, omega)
        return request

    def _transact(self, request: Telegram, timeout: float) -> _Reply:
        """Send one request and wait for its reply (or an error telegram) up to `timeout`."""
        # A late reply to an earlier request must never pass for the answer to this one.
        self.flushed_bytes += len(self.link.read_available())
        self._parser.reset()
        if not self.link.write(request.encode()):
            return _Reply('port')
        expected = nav200.reply_code(request.code)
        expected_length = nav200.REPLY_LENGTHS.get(expected)
        deadline = self._clock() + timeout
        while not self._stop.is_set():
            remaining = deadline - self._clock()
            if remaining <= 0.0:
                return _Reply('timeout')
            readable = self.link.wait_readable(min(remaining, 0.1))
            data = self.link.read_available() if readable else b''
            if not self.link.is_open:
                return _Reply('port')
            if not data:
                continue
            stamp = self._stamp_clock()
            for item in self._parser.feed(data):
                if isinstance(item, CorruptFrame):
                    self.faults.record('bcc', f'bad BCC in {item.raw.hex(" ")}')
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
                    self.unexpected_replies += 1
        return _Reply('stopped')

    def _failed(self, request: Telegram, reply: _Reply, config: DriverConfig) -> None:
        """Account for a failed request; the next cycle starts over from standby."""
        if reply.kind == 'stopped':
            return
        self.initialised = False
        self.consecutive_failures += 1
        if reply.kind == 'timeout':
            self.faults.record('timeout', f'no reply to {request.code} within '
                                          f'{config.timeout:g} s')
        elif reply.kind == 'error':
            error = nav200.decode_error(reply.telegram)
            self.last_device_error = error.describe()
            self.faults.record('device_error', self.last_device_error)
        # 'bcc' was recorded per frame and 'port' by the link.

    def _announce(self) -> None:
        """Log each fault episode once when it starts and once when it ends."""
        now = self._clock()
        active = dict(list(self.faults.active.items()))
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


