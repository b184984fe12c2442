"""The emulated PLC against docs/plc-protocol.md, over a real pty with pyserial (no DDS).

`Pc` plays the PC side with pyserial and the codec only, as a test rig on the real truck would;
the PLC's internal timestamps are used where the requirement is about its own clock, and its
cycle count paces the PC's commands. Waits are conditions: N more feedback frames, N more
accepted commands, never a span of this machine's time.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
import itertools
import math
import random
import select
import statistics
import time
from typing import TypeVar

import pytest
import serial
from waiting import wait_until

from forklift_nav.plc.emulator import PlcEmulator, PlcState
from forklift_nav.plc.protocol import (
    COMMAND_PERIOD,
    CommandFrame,
    decode_feedback,
    encode_command,
    Fault,
    Feedback,
    FEEDBACK_PERIOD,
    FrameParser,
    Reject,
    TYPE_FEEDBACK,
    WATCHDOG_TIMEOUT,
)

TIMEOUT = 5.0        # generous deadline for anything that should take well under a second
T = TypeVar('T')


class Pc:
    """The PC end of the link: sends command frames, collects time-stamped feedback.

    `command` (v, delta, enable[, reserved]) is repeated every COMMAND_PERIOD of the PLC's
    clock, read from `plc_cycles` (its cycle count): that rate holds whether feedback comes or
    not.
    """

    def __init__(self, path: str, plc_cycles: Callable[[], int], cycle: float) -> None:
        self.path = path
        self.port = serial.Serial(path, 115200, timeout=0)
        self.parser = FrameParser([TYPE_FEEDBACK])
        self.feedback: list[tuple[float, Feedback]] = []
        self.seq = 0
        self.last_write = 0.0                   # [s] monotonic, to measure from outside
        self.command: tuple[float, float, bool] | tuple[float, float, bool, int] | None = None
        self._plc_cycles = plc_cycles
        self._every = round(COMMAND_PERIOD / cycle)         # PLC cycles between two commands
        self._sent_at: int | None = None                    # the PLC's cycle count then

    def send(self, v: float, delta: float, enable: bool, reserved: int = 0, *,
             corrupt: bool = False) -> CommandFrame:
        cmd = CommandFrame(self.seq, v, delta, enable, reserved)
        self.seq = (self.seq + 1) & 0xFF
        raw = encode_command(cmd)
        if corrupt:
            raw = raw[:-1] + bytes((raw[-1] ^ 0x01,))
        self.port.write(raw)
        self.last_write = time.monotonic()
        self._sent_at = self._plc_cycles()
        return cmd

    def poll(self, timeout: float) -> None:
        readable, _, _ = select.select([self.port.fileno()], [], [], timeout)
        if readable:
            data = self.port.read(max(1, self.port.in_waiting))
            now = time.monotonic()
            self.feedback += [(now, decode_feedback(f)) for f in self.parser.feed(data)]

    @property
    def latest(self) -> Feedback | None:
        return self.feedback[-1][1] if self.feedback else None

    def step(self) -> None:
        """Send `command` if a command period of the PLC has passed, then poll 10 ms."""
        if self.command is not None and (
                self._sent_at is None or self._plc_cycles() - self._sent_at >= self._every):
            self.send(*self.command)
        self.poll(0.01)

    def until(self, condition: Callable[[], T], what: str, timeout: float = TIMEOUT) -> T:
        """Keep the link going (`step`) until `condition()` is truthy; its value."""
        return wait_until(condition, what, timeout, self.step, lambda: f'last {self.latest}')

    def wait_for(self, predicate: Callable[[Feedback], bool],
                 timeout: float = TIMEOUT) -> Feedback:
        """Keep the link going until a new feedback frame satisfies `predicate`."""
        seen = len(self.feedback)

        def found() -> Feedback | None:
            nonlocal seen
            new, seen = self.feedback[seen:], len(self.feedback)
            return next((fb for _, fb in new if predicate(fb)), None)
        return self.until(found, 'such a feedback frame', timeout)

    def frames(self, count: int) -> list[Feedback]:
        """Keep the link going until `count` more feedback frames came: a span of PLC time."""
        start = len(self.feedback)
        self.until(lambda: len(self.feedback) >= start + count, f'{count} feedback frames')
        return [fb for _, fb in self.feedback[start:]]

    def close(self) -> None:
        self.port.close()


@pytest.fixture
def plc(tmp_path) -> Iterator[PlcEmulator]:
    emulator = PlcEmulator(link_path=str(tmp_path / 'plc')).start()
    yield emulator
    emulator.stop()


def pc_of(plc: PlcEmulator) -> Pc:
    """A `Pc` on the emulator's port, paced by its cycle count."""
    return Pc(plc.path, lambda: plc.counters()['cycles'], plc.cycle)


@pytest.fixture
def pc(plc: PlcEmulator) -> Iterator[Pc]:
    side = pc_of(plc)
    yield side
    side.close()


def drive(pc: Pc, v: float = 0.5, delta: float = 0.2) -> Feedback:
    """Enable and wait until the wheel runs at about v."""
    pc.command = (v, delta, True)
    return pc.wait_for(lambda fb: fb.enabled and abs(fb.v - v) < 0.05
                       and abs(fb.delta - delta) < 0.01)


def test_follows_commands_and_reports_feedback(plc: PlcEmulator, pc: Pc) -> None:
    assert pc.wait_for(lambda fb: True).enabled is False           # powers up DISABLED
    fb = drive(pc, 0.5, 0.2)
    assert fb.cmd_seq in {(pc.seq - k) & 0xFF for k in (1, 2, 3)}
    assert (fb.fault, fb.reject) == (Fault.NONE, Reject.NONE)
    assert fb.steer_count == pytest.approx(fb.delta * plc.config.steer_counts_per_rad, abs=2)
    first = pc.latest
    pc.frames(12)                                                   # 0.48 s of the PLC's
    last = pc.latest
    # The drive count covers the distance the measured speed gives over the PLC's time.
    turned = (last.drive_count - first.drive_count) / plc.config.drive_counts_per_rev
    plc_time = ((last.seq - first.seq) & 0xFF) * FEEDBACK_PERIOD
    assert 2.0 * math.pi * turned * plc.actuators.p.wheel_radius == pytest.approx(
        last.v * plc_time, rel=0.05)
    # One frame every 40 ms, SEQ +1 each time.
    times = [t for t, _ in pc.feedback[-12:]]
    assert statistics.median(b - a for a, b in itertools.pairwise(times)) == pytest.approx(
        FEEDBACK_PERIOD, abs=0.005)
    seqs = [fb.seq for _, fb in pc.feedback]
    assert all((b - a) & 0xFF == 1 for a, b in itertools.pairwise(seqs))


class Wheel:
    """The wheel speed of every PLC cycle (the emulator's `on_step`), with its PLC time."""

    def __init__(self, plc: PlcEmulator) -> None:
        self.cycle = plc.cycle
        self.speeds: list[float] = []                               # mean over each cycle
        self.ramp: list[float] = []                                 # the ramp's output
        self._plc = plc
        plc.on_step = self._step

    def _step(self, v_mean: float, _delta: float, _h: float) -> None:
        self.speeds.append(v_mean)                                  # in the PLC thread,
        self.ramp.append(self._plc.drive_setpoint[0])               # under its (R)lock

    def mark(self) -> int:
        with self._plc._lock:
            return len(self.speeds)

    def max_rate(self, values: list[float], start: int) -> float:
        """The largest |dv/dt| [m/s^2] between consecutive cycles from `start` on."""
        part = values[start:]
        return max(abs(b - a) / self.cycle for a, b in itertools.pairwise(part))

    def stopped_after(self, start: int, v: float = 0.01) -> float:
        """PLC seconds from cycle `start` until the wheel is below `v`."""
        index = next(i for i, s in enumerate(self.speeds[start:]) if abs(s) < v)
        return index * self.cycle


TRUE_A_LIMIT = 1.6       # [m/s^2] the truck's acceptance figure for any fault


@pytest.mark.parametrize('cause', ['watchdog', 'enable off'])
def test_speed_steps_and_stops_are_ramped_at_a_stop(plc: PlcEmulator, pc: Pc,
                                                   cause: str) -> None:
    wheel = Wheel(plc)
    drive(pc, 0.0, 0.0)
    up = wheel.mark()
    drive(pc, 0.9, 0.0)                                             # a step 0 -> 0.9 m/s
    assert wheel.max_rate(wheel.ramp, up) <= plc.config.a_stop + 1e-9
    assert max(wheel.speeds[up:]) <= 0.9 + 0.01                     # no overshoot to speak of
    start = wheel.mark()
    if cause == 'watchdog':
        pc.command = None                                           # the PC goes silent
        pc.wait_for(lambda fb: fb.watchdog)
    else:
        pc.command = (0.0, 0.0, False)
        pc.wait_for(lambda fb: not fb.enabled)
    assert plc.setpoint[0] == 0.0                                   # immediate in onset
    pc.wait_for(lambda fb: fb.v == 0.0)
    a_stop = plc.config.a_stop
    assert a_stop == 1.5
    assert wheel.max_rate(wheel.ramp, start) <= a_stop + 1e-9      # PLC-15, exactly
    assert wheel.max_rate(wheel.speeds, up) <= TRUE_A_LIMIT         # the wheel itself
    # A ramp, not a step: 0.9 m/s takes 0.6 s at 1.5 m/s^2 (the PD loop lags a little).
    trip = start + next(i for i, r in enumerate(wheel.ramp[start:]) if r < 0.9)
    assert 0.55 <= wheel.stopped_after(trip) <= 0.8
    print(f'{cause}: 0.9 m/s to standstill in {wheel.stopped_after(trip):.2f} s, '
          f'max {wheel.max_rate(wheel.speeds, start):.2f} m/s^2')


def test_emergency_stop_stays_immediate(plc: PlcEmulator, pc: Pc) -> None:
    wheel = Wheel(plc)
    drive(pc, 0.9, 0.0)
    start = wheel.mark()
    plc.set_estop(True)
    pc.wait_for(lambda fb: fb.estop and fb.v == 0.0)
    # Category 0: past the ramp, the PD loop brakes at full voltage, far faster than 1.5 m/s^2.
    cut = start + wheel.ramp[start:].index(0.0)
    assert wheel.ramp[cut - 1] > 0.85                               # from speed to 0 at once
    assert wheel.stopped_after(cut) < 0.2                           # 0.6 s on the ramp
    assert wheel.max_rate(wheel.speeds, start) > 5.0


def test_watchdog_trips_at_200_ms_and_brakes(plc: PlcEmulator, pc: Pc) -> None:
    drive(pc, 0.8, 0.0)
    pc.command = None                                               # the PC goes silent
    fb = pc.wait_for(lambda fb: fb.watchdog)
    observed = pc.feedback[-1][0] - pc.last_write
    # PLC-6 on the PLC's clock: the first cycle at least 200 ms after the last frame.
    tripped_after = plc.trip_time - plc.last_valid_rx
    assert WATCHDOG_TIMEOUT <= tripped_after <= WATCHDOG_TIMEOUT + plc.cycle + 1e-6
    # And from the outside: never early (lateness here is only this machine's scheduling).
    assert observed >= WATCHDOG_TIMEOUT
    assert observed < WATCHDOG_TIMEOUT + 1.0
    assert (fb.fault, fb.faulted, fb.enabled) == (Fault.WATCHDOG, True, False)
    assert plc.setpoint[0] == 0.0
    pc.wait_for(lambda fb: fb.v == 0.0)
    assert abs(plc.actuators.v) < 1e-3
    print(f'watchdog: tripped {tripped_after * 1e3:.1f} ms after the last frame (PLC clock), '
          f'seen {observed * 1e3:.1f} ms after it was written')


def test_watchdog_trip_is_latched_until_enable_is_cleared(plc: PlcEmulator, pc: Pc) -> None:
    drive(pc)
    pc.command = None
    pc.wait_for(lambda fb: fb.watchdog)
    pc.command = (0.5, 0.2, True)                                   # the PC is back
    resumed = pc.send(0.5, 0.2, True)
    fb = pc.wait_for(lambda fb: fb.cmd_seq == resumed.seq)          # accepted ...
    pc.wait_for(lambda fb: fb.v == 0.0)                             # the stop ramp ends
    held = pc.frames(8)                                             # 0.32 s of ENABLE 1
    assert not any(fb.enabled for fb in held)
    fb = pc.latest
    assert fb.watchdog and not fb.enabled and fb.v == 0.0           # ... but not applied
    assert plc.setpoint[0] == plc.drive_setpoint[0] == 0.0
    assert plc.state is PlcState.TRIPPED
    pc.command = (0.0, 0.2, False)
    fb = pc.wait_for(lambda fb: not fb.faulted)
    assert not fb.watchdog and not fb.enabled
    drive(pc)                                                       # then ENABLE 1 enables


@pytest.mark.parametrize(('bad', 'reject'), [
    ({'v': 2.0}, Reject.SPEED), ({'v': -1.501}, Reject.SPEED), ({'delta': 1.7}, Reject.STEERING),
    ({'reserved': 0x02}, Reject.FLAGS)])
def test_out_of_range_command_is_refused_not_clipped(plc: PlcEmulator, pc: Pc, bad: dict,
                                                     reject: Reject) -> None:
    drive(pc, 0.5, 0.2)
    good_seq = (pc.seq - 1) & 0xFF
    fields = {'v': 0.5, 'delta': 0.2, **bad}
    refused = CommandFrame(0, fields['v'], fields['delta'], True, fields.get('reserved', 0))
    pc.command = (refused.v, refused.delta, True, refused.reserved)   # keep sending the bad one
    peak = 0.0

    def refused_and_braked() -> Feedback | None:
        nonlocal peak
        peak = max(peak, abs(plc.actuators.v))
        fb = pc.latest
        return fb if fb is not None and fb.reject == reject and fb.v == 0.0 \
            and fb.watchdog else None
    fb = pc.until(refused_and_braked, 'the refusal')
    assert fb.cmd_seq == good_seq                                   # never accepted
    assert plc.last_command.seq == good_seq
    assert peak < 0.55 and abs(plc.actuators.delta - 0.2) < 0.01   # nothing of it applied
    assert plc.counters()['refused'] >= 1
    # Refused frames do not feed the watchdog (PLC-4 e), so it tripped as well.
    assert fb.fault == Fault.WATCHDOG


def test_crc_error_burst_trips_but_a_single_error_does_not(plc: PlcEmulator, pc: Pc) -> None:
    drive(pc)
    pc.send(0.5, 0.2, True, corrupt=True)
    fb = pc.wait_for(lambda fb: fb.crc_errors == 1)
    quiet = pc.frames(16)                           # 0.64 s: outside the 500 ms window
    assert all(fb.enabled and fb.fault == Fault.NONE for fb in quiet)
    for errors in (2, 3, 4):                        # three within 500 ms, each one counted
        pc.send(0.5, 0.2, True, corrupt=True)
        pc.wait_for(lambda fb, errors=errors: fb.crc_errors == errors)
    fb = pc.wait_for(lambda fb: fb.fault == Fault.CRC_BURST)
    assert fb.crc_errors == 4 and not fb.enabled and not fb.watchdog
    pc.wait_for(lambda fb: fb.v == 0.0)


def test_garbage_before_a_frame_is_skipped(plc: PlcEmulator, pc: Pc) -> None:
    drive(pc, 0.3, 0.0)
    rng = random.Random(11)
    # Start bytes and near-miss headers, but no complete header: skipped, not CRC errors.
    noise = bytes(rng.randrange(256) for _ in range(1000)) + b'\xa5' * 20 + b'\xa5\x05\x02' * 5
    assert b'\xa5\x05\x01' not in noise
    accepted = plc.counters()['accepted']
    pc.port.write(noise)
    cmd = pc.send(0.4, -0.1, True)
    fb = pc.wait_for(lambda fb: fb.cmd_seq == cmd.seq)
    assert plc.last_command == cmd
    assert plc.counters()['accepted'] == accepted + 1               # nothing from the noise
    assert plc.counters()['garbage_bytes'] >= 1000
    assert fb.enabled and fb.crc_errors == 0


def test_feedback_faults_can_be_injected(plc: PlcEmulator, pc: Pc) -> None:
    drive(pc)
    seq = pc.latest.seq
    plc.inject_garbage()
    plc.inject_bad_crc(2)
    # The two corrupted frames come next (after one in flight); a good one after them.
    fb = pc.wait_for(lambda fb: (fb.seq - seq) & 0xFF > 4)
    assert pc.parser.crc_errors >= 2 and pc.parser.garbage_bytes > 0
    assert fb.enabled                                               # the link carries on
    plc.set_silent(True)
    sent = plc.counters()
    last_seq = (sent['feedback_sent'] + sent['feedback_dropped'] - 1) & 0xFF
    pc.until(lambda: pc.latest.seq == last_seq, 'the frame in flight')
    count = len(pc.feedback)
    accepted = plc.counters()['accepted']
    pc.until(lambda: plc.counters()['accepted'] >= accepted + 6,    # 0.3 s of commands
             'commands while silent')
    assert len(pc.feedback) == count
    plc.set_silent(False)
    fb = pc.wait_for(lambda fb: True)
    assert fb.enabled and fb.cmd_seq == (pc.seq - 1) & 0xFF


def test_emergency_stop_trips_and_needs_release_and_enable_off(plc: PlcEmulator,
                                                                pc: Pc) -> None:
    drive(pc)
    plc.set_estop(True)
    fb = pc.wait_for(lambda fb: fb.estop)
    assert (fb.fault, fb.enabled) == (Fault.ESTOP, False)
    pc.wait_for(lambda fb: fb.v == 0.0)
    pc.command = (0.0, 0.2, False)
    held = pc.frames(5)                                             # 0.2 s of ENABLE 0
    assert not plc.last_command.enable
    assert all(fb.faulted for fb in held)                           # still pressed
    plc.set_estop(False)
    fb = pc.wait_for(lambda fb: not fb.estop and not fb.faulted)
    assert not fb.enabled
    drive(pc)


def test_manual_mode_ignores_the_pc(plc: PlcEmulator, pc: Pc) -> None:
    drive(pc)
    plc.set_manual(True)
    pc.wait_for(lambda fb: fb.manual and not fb.enabled)
    held = pc.frames(8)                                             # 0.32 s of ENABLE 1
    assert not any(fb.enabled or fb.faulted for fb in held)
    plc.set_manual(False)
    pc.wait_for(lambda fb: not fb.manual)
    drive(pc)


def test_internal_fault_trips(plc: PlcEmulator, pc: Pc) -> None:
    drive(pc)
    plc.set_drive_fault(Fault.DRIVE_ENCODER)
    fb = pc.wait_for(lambda fb: fb.faulted)
    assert fb.fault == Fault.DRIVE_ENCODER and not fb.enabled
    plc.set_drive_fault(Fault.NONE)
    pc.command = (0.0, 0.2, False)
    pc.wait_for(lambda fb: not fb.faulted)


def test_port_vanishes_and_reappears(plc: PlcEmulator, pc: Pc) -> None:
    drive(pc)
    pc.command = None
    plc.unplug()
    with pytest.raises((serial.SerialException, OSError)):    # the pty is gone
        for _ in range(100):
            pc.poll(0.01)
            pc.port.write(b'x')
    wait_until(lambda: plc.watchdog_tripped, 'the watchdog trip', TIMEOUT)   # the PLC notices
    plc.replug()
    pc.close()
    pc.port = serial.Serial(pc.path, 115200, timeout=0)
    pc.parser.reset()
    fb = pc.wait_for(lambda fb: True)
    assert fb.watchdog                                              # tripped while unplugged
    pc.command = (0.0, 0.2, False)
    pc.wait_for(lambda fb: not fb.faulted)
    drive(pc)


def test_on_step_runs_in_lock_step_with_the_actuators(tmp_path) -> None:
    steps: list[tuple[float, float, float]] = []
    with PlcEmulator(link_path=str(tmp_path / 'plc'),
                     on_step=lambda v, d, h: steps.append((v, d, h))) as plc:
        pc = pc_of(plc)
        try:
            start = time.monotonic()
            drive(pc, 0.5, 0.1)
            pc.frames(8)
            with plc._lock:                                        # a consistent snapshot
                cycles, wheel_angle = plc.counters()['cycles'], plc.actuators.wheel_angle
                travelled = sum(v * h for v, _, h in steps)
                n = len(steps)
            elapsed = time.monotonic() - start
        finally:
            pc.close()
    assert n == cycles
    assert {h for _, _, h in steps} == {plc.cycle}
    assert travelled == pytest.approx(wheel_angle * plc.actuators.p.wheel_radius)
    assert n == pytest.approx(elapsed / plc.cycle, rel=0.25)        # real time, roughly
