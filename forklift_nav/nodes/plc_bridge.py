"""ROS 2 node `plc_bridge`: `drive_command` to the PLC over RS-232, the PLC's feedback back.

A thin shell around `plc_protocol` (frames, PC-side rules) and `serial_link` (the port).
One worker thread owns the port: it sends command frames at the fixed rate, at once when a
new set point arrives, and reads and republishes feedback; the executor only runs the
subscription, the parameter services and /diagnostics, so it never waits on serial I/O.
See docs/plc_bridge.md for parameters, topics and diagnostics.
"""
from __future__ import annotations

from array import array
from collections.abc import Sequence
import contextlib
from dataclasses import dataclass
import math
import os
import threading
import time
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from forklift_nav.core.health import ERROR, FaultLog, HealthReport, OK, RateMeter, STALE, WARN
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
from forklift_nav.ports.serial_link import SerialLink
from forklift_nav.ros.diagnostics import DiagnosticsPublisher
from forklift_nav.ros.node_main import run_node

# Declared defaults; they equal config/forklift_nav.yaml (checked by test_plc_bridge.py).
DEFAULTS: dict[str, Any] = {
    'port': '/dev/ttyS0',
    'baudrate': 115200,
    'send_rate': 20.0,
    'command_timeout': 0.3,
    'feedback_timeout': 0.2,
    'limits.v_max': 1.5,
    'limits.delta_max': 1.5708,
    'truck.wheel_radius': 0.15,
    'traction_joint': 'traction_joint',
    'steering_joint': 'steering_joint',
    'encoder.drive_counts_per_rev': 102400.0,
    'encoder.steer_counts_per_rad': 10430.378,
    'diagnostic_updater.period': 1.0,
}

_DESCRIPTIONS: dict[str, tuple[str, tuple[float, float] | None, bool]] = {
    # name: (description, (min, max) or None, read_only)
    'port': ('serial device of the PLC link', None, True),
    'baudrate': ('serial speed [bit/s], 8N1; must match the PLC', (1200, 921600), True),
    'send_rate': ('fixed command-frame rate [Hz]; one lost frame must not trip the PLC watchdog',
                  (15.0, 100.0), False),
    'command_timeout': ('drive_command older than this [s]: zero speed, steering held',
                        (0.05, 2.0), False),
    'feedback_timeout': ('no PLC feedback for this long [s]: link reported down',
                         (0.05, 2.0), False),
    'limits.v_max': ('|v_d| limit [m/s]; beyond it drive_command is refused', (0.01, 5.0), False),
    'limits.delta_max': ('|delta_d| limit [rad]; beyond it drive_command is refused',
                         (0.01, 3.1416), False),
    'truck.wheel_radius': ('drive wheel radius r_r [m]: v = omega r_r', (0.01, 1.0), False),
    'traction_joint': ('JointState name of the drive wheel', None, False),
    'steering_joint': ('JointState name of the steering axis', None, False),
    'encoder.drive_counts_per_rev': ('drive encoder counts per wheel revolution',
                                     (1.0, 1e9), False),
    'encoder.steer_counts_per_rad': ('steering encoder counts per radian', (1.0, 1e9), False),
    'diagnostic_updater.period': ('/diagnostics period [s]', (0.05, 10.0), True),
}

REFUSAL_KINDS = ('malformed', 'unknown_joint', 'not_finite', 'out_of_range')
_LIMIT_SLACK = 1e-9          # float rounding of v = omega r_r must not refuse a v_max command
STEER_MISMATCH = 0.01        # [rad] steering count vs angle: the scaling parameter is wrong


class CommandRefused(ValueError):
    """A drive_command that is not used; `kind` is one of REFUSAL_KINDS."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class BridgeConfig:
    """The runtime parameters, as one immutable snapshot the threads can share."""

    send_rate: float
    command_timeout: float
    feedback_timeout: float
    v_max: float
    delta_max: float
    wheel_radius: float
    traction_joint: str
    steering_joint: str
    drive_counts_per_rev: float
    steer_counts_per_rad: float


def parse_drive_command(names: Sequence[str], positions: Sequence[float],
                        velocities: Sequence[float], efforts: Sequence[float],
                        cfg: BridgeConfig) -> tuple[float, float]:
    """(v_d [m/s], delta_d [rad]) of a JointState drive command, or raise CommandRefused.

    The steering joint's position is delta_d, the traction joint's velocity the wheel's
    rad/s; the other fields are ignored (NaN by convention). Nothing is clipped.
    """
    n = len(names)
    if len(positions) != n or len(velocities) != n or len(efforts) not in (0, n):
        raise CommandRefused('malformed', f'{n} names but {len(positions)} positions, '
                             f'{len(velocities)} velocities, {len(efforts)} efforts')
    unknown = sorted(set(names) - {cfg.steering_joint, cfg.traction_joint})
    if unknown:
        raise CommandRefused('unknown_joint', f'unknown joint(s) {unknown}; expected '
                             f'{cfg.steering_joint!r} and {cfg.traction_joint!r}')
    if len(set(names)) != n or n != 2:
        raise CommandRefused('malformed', f'needs {cfg.steering_joint!r} and '
                             f'{cfg.traction_joint!r} once each, got {list(names)}')
    delta = float(positions[list(names).index(cfg.steering_joint)])
    omega = float(velocities[list(names).index(cfg.traction_joint)])
    if not (math.isfinite(delta) and math.isfinite(omega)):
        raise CommandRefused('not_finite', f'steering position {delta}, traction velocity '
                             f'{omega} rad/s')
    v = omega * cfg.wheel_radius
    if abs(v) > cfg.v_max + _LIMIT_SLACK or abs(delta) > cfg.delta_max + _LIMIT_SLACK:
        raise CommandRefused('out_of_range', f'v_d {v:.4f} m/s (limit {cfg.v_max}), delta_d '
                             f'{delta:.4f} rad (limit {cfg.delta_max})')
    return v, delta


class PlcBridge(Node):
    """The node; `close()` stops the worker, which sends the last safe frame."""

    def __init__(self) -> None:
        super().__init__('plc_bridge')
        for name, default in DEFAULTS.items():
            text, limits, read_only = _DESCRIPTIONS[name]
            desc = ParameterDescriptor(description=text, read_only=read_only)
            if limits is not None and isinstance(default, int):
                desc.integer_range = [IntegerRange(from_value=int(limits[0]),
                                                   to_value=int(limits[1]), step=0)]
            elif limits is not None:
                desc.floating_point_range = [FloatingPointRange(
                    from_value=limits[0], to_value=limits[1], step=0.0)]
            self.declare_parameter(name, default, desc)
        self.port = self.get_parameter('port').value
        self.baudrate = self.get_parameter('baudrate').value
        self._cfg = self._read_config()
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._lock = threading.Lock()
        self._commander = PcCommander(1.0 / self._cfg.send_rate, self._cfg.command_timeout)
        self._faults = FaultLog()          # link faults, logged once per episode
        self._refusals = FaultLog()        # drive_command refusals, logged once per kind
        self._link = SerialLink(self.port, self.baudrate, faults=self._faults,
                                backoff_initial=0.1, backoff_max=1.0)
        self._parser = FrameParser([TYPE_FEEDBACK])
        self._unwrap = CountUnwrapper()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)

        # Shared state: written by the worker or the subscription, read by /diagnostics.
        self._accepted = 0
        self._refused = dict.fromkeys(REFUSAL_KINDS, 0)
        self._last_refusal = ''
        self._command_rate = RateMeter()
        self._frame_rate = RateMeter()
        self._feedback_rate = RateMeter()
        self._feedback: Feedback | None = None
        self._feedback_time: float | None = None
        self._opened_time: float | None = None
        self._seq_gaps = 0
        self._watchdog_trips = 0
        self._crc_burst_trips = 0
        self._estops = 0
        self._steer_mismatch = 0.0
        self._port_down_logged = False
        self._final_frame_sent = False
        self._last_hold = Hold.NONE
        self._reported = {'crc': 0, 'garbage': 0, 'refused': 0}

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self._feedback_pub = self.create_publisher(JointState, 'drive_feedback', qos)
        self._feedback_msg = JointState(name=[self._cfg.steering_joint,
                                              self._cfg.traction_joint])
        self.create_subscription(JointState, 'drive_command', self._on_drive_command, qos)
        self._diagnostics = DiagnosticsPublisher(
            self, self._report, self.get_parameter('diagnostic_updater.period').value)
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._run, name='plc_link', daemon=True)
        self._worker.start()
        self.get_logger().info(f'PLC link on {self.port} at {self.baudrate} bit/s, '
                               f'{self._cfg.send_rate:g} Hz command frames')

    # -- parameters ---------------------------------------------------------------------

    def _read_config(self) -> BridgeConfig:
        def g(name: str) -> Any:
            return self.get_parameter(name).value
        return BridgeConfig(
            g('send_rate'), g('command_timeout'), g('feedback_timeout'), g('limits.v_max'),
            g('limits.delta_max'), g('truck.wheel_radius'), g('traction_joint'),
            g('steering_joint'), g('encoder.drive_counts_per_rev'),
            g('encoder.steer_counts_per_rad'))

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        names = {'traction_joint': self._cfg.traction_joint,
                 'steering_joint': self._cfg.steering_joint}
        names.update({p.name: p.value for p in params if p.name in names})
        if not all(names.values()) or len(set(names.values())) != 2:
            return SetParametersResult(successful=False,
                                       reason='joint names must be non-empty and distinct')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        self._cfg = self._read_config()
        with self._lock:
            self._commander.set_timing(1.0 / self._cfg.send_rate, self._cfg.command_timeout)
        self._wake()

    # -- drive_command (executor thread) ------------------------------------------------

    def _on_drive_command(self, msg: JointState) -> None:
        now = time.monotonic()
        try:
            v, delta = parse_drive_command(msg.name, msg.position, msg.velocity, msg.effort,
                                           self._cfg)
        except CommandRefused as exc:
            with self._lock:
                self._refused[exc.kind] += 1
                self._last_refusal = f'{exc.kind}: {exc}'
            if self._refusals.record(exc.kind, str(exc)):
                self.get_logger().warning(
                    f'drive_command refused ({exc.kind}): {exc}. Further refusals of this '
                    'kind are counted in /diagnostics, not logged.')
            return
        with self._lock:
            self._commander.submit(v, delta, now)
            self._accepted += 1
            self._command_rate.tick()
        self._wake()

    def _wake(self) -> None:
        with contextlib.suppress(BlockingIOError):      # else a wake-up is already pending
            os.write(self._wake_w, b'\0')

    # -- the worker: owns the serial port -----------------------------------------------

    def _run(self) -> None:
        link = self._link
        while not self._stop.is_set():
            if not link.is_open and not self._open(time.monotonic()):
                link.wait_readable(0.05, self._wake_r)
                self._drain_wake()
                continue
            now = time.monotonic()
            with self._lock:
                command = self._commander.next_command(now) if now >= self._commander.due() \
                    else None
                due = self._commander.due()
            if command is not None:
                self._send(command)
                now = time.monotonic()
            deadline = min(due, now + 0.05)
            if link.wait_readable(max(0.0, deadline - now), self._wake_r):
                data = link.read_available()
                if data:
                    self._on_bytes(data)
            now = time.monotonic()
            if now < deadline:                          # woken early: maybe by a new set point
                self._drain_wake()
            self._check_feedback_age(now)
        if link.is_open:
            with self._lock:
                command = self._commander.final_command()
            self._final_frame_sent = link.write(encode_command(command))
        link.close()

    def _open(self, now: float) -> bool:
        if not self._link.ensure_open():
            if not self._port_down_logged:
                self._port_down_logged = True
                self.get_logger().error(f'PLC port down: {self._link.last_error}; '
                                        're-opening with back-off')
            return False
        self._parser.reset()
        self._opened_time = now
        if self._port_down_logged:
            self._port_down_logged = False
            self.get_logger().info(f'PLC port {self.port} re-opened')
        return True

    def _drain_wake(self) -> None:
        with contextlib.suppress(BlockingIOError):
            os.read(self._wake_r, 64)

    def _send(self, command: CommandFrame) -> None:
        if self._link.write(encode_command(command)):
            self._frame_rate.tick()

    def _on_bytes(self, data: bytes) -> None:
        parser = self._parser
        crc, garbage = parser.crc_errors, parser.garbage_bytes
        frames = parser.feed(data)
        if parser.crc_errors > crc and self._faults.record(
                'crc', f'{parser.crc_errors} feedback CRC errors'):
            self.get_logger().warning('CRC errors on the PLC feedback; resynchronising')
        if parser.garbage_bytes > garbage and self._faults.record(
                'garbage', f'{parser.garbage_bytes} bytes skipped'):
            self.get_logger().warning('garbage bytes on the PLC link; resynchronising')
        for frame in frames:
            self._on_feedback(decode_feedback(frame), time.monotonic())

    def _on_feedback(self, fb: Feedback, now: float) -> None:
        cfg = self._cfg
        nanoseconds = self.get_clock().now().nanoseconds
        previous = self._feedback
        changed = previous is None or (fb.status, fb.fault, fb.reject) != (
            previous.status, previous.fault, previous.reject)
        with self._lock:
            if changed:
                self._commander.observe(fb)             # a function of these three bytes
            hold = self._commander.hold
            self._feedback, self._feedback_time = fb, now
            self._feedback_rate.tick()
            if previous is not None:
                self._seq_gaps += (fb.seq - previous.seq - 1) & 0xFF
            self._steer_mismatch = fb.steer_count / cfg.steer_counts_per_rad - fb.delta
        if self._faults.clear('feedback'):
            self.get_logger().info('PLC feedback resumed')
        if changed or hold is not self._last_hold:
            self._log_plc_events(previous, fb, hold)
        wheel_angle = 2.0 * math.pi * self._unwrap.update(fb.drive_count) \
            / cfg.drive_counts_per_rev
        # One message, refilled: array('d') fields skip the per-element checks of a list.
        msg = self._feedback_msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(nanoseconds, 10 ** 9)
        if msg.name[0] != cfg.steering_joint or msg.name[1] != cfg.traction_joint:
            msg.name = [cfg.steering_joint, cfg.traction_joint]
        msg.position = array('d', (fb.delta, wheel_angle))
        msg.velocity = array('d', (fb.delta_rate, fb.v / cfg.wheel_radius))
        try:
            self._feedback_pub.publish(msg)
        except Exception as exc:                        # the context ends under us at shutdown
            if self.context.ok() and self._faults.record('publish', str(exc)):
                self.get_logger().error(f'cannot publish drive_feedback: {exc}')

    def _log_plc_events(self, previous: Feedback | None, fb: Feedback, hold: Hold) -> None:
        """One log line per PLC state change; counts the trips for /diagnostics."""
        log = self.get_logger()
        was = previous if previous is not None else Feedback(0, 0, 0, 0, 0, 0.0, 0.0, 0.0,
                                                             0, 0, 0)
        if fb.watchdog and not was.watchdog:
            self._watchdog_trips += 1
            log.error('PLC watchdog tripped: no valid command frame for 200 ms')
        if fb.fault == Fault.CRC_BURST and was.fault != Fault.CRC_BURST:
            self._crc_burst_trips += 1
        if fb.estop and not was.estop:
            self._estops += 1
            log.error('PLC reports EMERGENCY STOP')
        if fb.manual != was.manual:
            log.warning(f'PLC {"in" if fb.manual else "left"} manual mode')
        if fb.fault != was.fault:
            if fb.fault == Fault.NONE:
                log.info('PLC fault cleared')
            elif fb.fault not in (Fault.WATCHDOG, Fault.ESTOP):     # those have a line above
                log.error(f'PLC fault: {code_name(Fault, fb.fault)}')
        if fb.reject and self._faults.record('reject', code_name(Reject, fb.reject)):
            log.error(f'PLC refused command frame: {code_name(Reject, fb.reject)} (the limits '
                      'of the bridge and the PLC differ)')
        elif not fb.reject:
            self._faults.clear('reject')
        if hold is not self._last_hold:
            self._last_hold = hold
            log.warning({
                Hold.NONE: 'PLC re-armed: ENABLE on',
                Hold.LINK_TRIP: 'PLC link trip: ENABLE off until the PLC clears its latch',
                Hold.STOP: 'PLC stop (e-stop, manual mode or fault): ENABLE off',
                Hold.AWAIT_ZERO: 'PLC stop cleared: ENABLE stays off until a zero-speed '
                                 'drive_command arrives'}[hold])

    def _check_feedback_age(self, now: float) -> None:
        since = self._feedback_time if self._feedback_time is not None else self._opened_time
        if (since is not None and self._link.is_open
                and now - since > self._cfg.feedback_timeout
                and self._faults.record('feedback', f'no feedback for {now - since:.2f} s')):
            self.get_logger().error(f'no feedback from the PLC for {self._cfg.feedback_timeout} s')

    # -- /diagnostics (executor thread) -------------------------------------------------

    def _report(self) -> list[HealthReport]:
        now = time.monotonic()
        cfg, link, parser = self._cfg, self._link, self._parser
        with self._lock:
            fb, fb_time = self._feedback, self._feedback_time
            age = self._commander.age(now)
            stale = self._commander.stale(now)
            hold = self._commander.hold
            last = self._commander.last
            refused = dict(self._refused)
            last_refusal = self._last_refusal
            accepted = self._accepted
        feedback_age = math.inf if fb_time is None else now - fb_time
        feedback_down = 'feedback' in self._faults.active
        new = {'crc': parser.crc_errors - self._reported['crc'],
               'garbage': parser.garbage_bytes - self._reported['garbage'],
               'refused': sum(refused.values()) - self._reported['refused']}
        self._reported = {'crc': parser.crc_errors, 'garbage': parser.garbage_bytes,
                          'refused': sum(refused.values())}
        for kind in ('crc', 'garbage'):
            if not new[kind]:
                self._faults.clear(kind)               # the next burst is logged again

        if not link.is_open:
            level, message = ERROR, f'port closed: {link.last_error}'
        elif feedback_down:
            level, message = ERROR, f'no feedback from the PLC for {feedback_age:.2f} s'
        elif new['crc'] or new['garbage']:
            level, message = WARN, (f'{new["crc"]} CRC errors, {new["garbage"]} garbage bytes '
                                    'since the last report')
        else:
            level, message = OK, 'link up'
        statuses = [HealthReport('serial link', level, message, self.port, {
            'port': self.port, 'baudrate': self.baudrate, 'connected': link.is_open,
            'opens': link.opens, 'reconnects': max(0, link.opens - 1),
            'bytes_rx': link.bytes_rx, 'bytes_tx': link.bytes_tx,
            'command_frame_rate_hz': self._frame_rate.rate(),
            'feedback_frames': parser.frames, 'feedback_rate_hz': self._feedback_rate.rate(),
            'feedback_age_s': feedback_age, 'feedback_seq_gaps': self._seq_gaps,
            'crc_errors': parser.crc_errors, 'garbage_bytes': parser.garbage_bytes,
            'port_errors': self._faults.count('port'), 'last_error': link.last_error})]

        if hold is not Hold.NONE:
            level, message = WARN, f'ENABLE held off ({hold.value})'
        elif stale:
            level, message = WARN, (f'drive_command stale ({age:.2f} s > '
                                    f'{cfg.command_timeout} s): sending zero speed')
        elif new['refused']:
            level, message = WARN, f'{new["refused"]} drive_command refused ({last_refusal})'
        elif math.isinf(age):
            level, message = OK, 'no drive_command yet: PLC kept disabled'
        else:
            level, message = OK, 'following drive_command'
        values: dict[str, object] = {
            'command_age_s': age, 'command_timeout_s': cfg.command_timeout, 'stale': stale,
            'hold': hold.value, 'drive_command_rate_hz': self._command_rate.rate(),
            'accepted': accepted, 'last_refusal': last_refusal}
        values.update({f'refused_{kind}': count for kind, count in refused.items()})
        if last is not None:
            values.update({'sent_seq': last.seq, 'sent_v_mps': last.v,
                           'sent_delta_rad': last.delta, 'sent_enable': last.enable})
        statuses.append(HealthReport('command', level, message, self.port, values))

        if fb is None or feedback_down:
            level, message = STALE, 'no PLC feedback'
        elif fb.estop:
            level, message = ERROR, 'EMERGENCY STOP'
        elif fb.fault:
            level, message = ERROR, f'fault {code_name(Fault, fb.fault)}'
        elif fb.reject:
            level, message = WARN, f'command refused: {code_name(Reject, fb.reject)}'
        elif fb.manual:
            level, message = WARN, 'manual mode'
        elif abs(self._steer_mismatch) > STEER_MISMATCH:
            level, message = WARN, 'steering count and angle disagree: check steer_counts_per_rad'
        else:
            level, message = OK, 'enabled' if fb.enabled else 'disabled'
        values = {'watchdog_trips': self._watchdog_trips,
                  'crc_burst_trips': self._crc_burst_trips, 'estop_events': self._estops}
        if fb is not None:
            values.update({
                'enabled': fb.enabled, 'estop': fb.estop, 'manual': fb.manual,
                'fault': fb.faulted, 'watchdog': fb.watchdog,
                'fault_code': code_name(Fault, fb.fault), 'reject': code_name(Reject, fb.reject),
                'cmd_seq': fb.cmd_seq, 'plc_crc_errors': fb.crc_errors,
                'v_mps': fb.v, 'delta_rad': fb.delta, 'drive_count': fb.drive_count,
                'steer_count': fb.steer_count, 'steer_mismatch_rad': self._steer_mismatch})
        statuses.append(HealthReport('plc', level, message, self.port, values))
        return statuses

    # -- shutdown -----------------------------------------------------------------------

    def close(self) -> bool:
        """Stop the worker, which sends zero speed with ENABLE off and closes the port.

        Returns whether that last frame went out (not if the port was down).
        """
        if not self._stop.is_set():
            self._stop.set()
            self._wake()
            self._worker.join(timeout=2.0)
            os.close(self._wake_r)
            os.close(self._wake_w)
        return self._final_frame_sent


def _last_words(node: PlcBridge) -> None:
    """The last frame: zero speed, ENABLE off (the context is still up to log it)."""
    if node.close():
        node.get_logger().info('sent zero speed with ENABLE off; PLC port closed')
    else:
        node.get_logger().warning('PLC port down at shutdown: no last frame sent; the PLC '
                                  'watchdog stops the truck')


def main(args: list[str] | None = None) -> int:
    """Entry point of the `plc_bridge` console script."""
    return run_node(PlcBridge, args, _last_words, name='plc_bridge')


if __name__ == '__main__':
    raise SystemExit(main())
