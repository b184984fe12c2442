"""`PlcSession` against the emulated PLC on a real pty, without DDS.

The rules are docs/plc-protocol.md, section 6, and docs/plc_bridge.md, "What goes to the PLC".

The PLC emulator records every command frame it receives; the session's callbacks record its
feedback and log lines. Where a rule is about the session's own times (the set-point
timeout, the re-open back-off) a `WorkerClock` stands still until the test moves it, so the
boundary is checked exactly and not on this machine's scheduling. Elsewhere the waits are
conditions, and the controller's 10 Hz set points are paced by the PLC's cycle count.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import replace
import itertools
import math
from pathlib import Path
import time
from typing import TypeVar

from manual_clock import WorkerClock
import pytest
from waiting import pause, wait_until

from forklift_nav.core.drive_joints import DriveState, JointStateRefused
from forklift_nav.core.health import ERROR, OK, STALE, WARN
from forklift_nav.params.params_file import node_params
from forklift_nav.plc.commander import Hold
from forklift_nav.plc.diagnostics import health_reports
from forklift_nav.plc.emulator import PlcConfig, PlcEmulator, PlcState
from forklift_nav.plc.protocol import CommandFrame, Feedback
from forklift_nav.plc.session import BridgeConfig, check_limits, PlcSession

CONFIG = BridgeConfig.from_params(node_params('plc_bridge'))     # as the PLC emulator's
TIMEOUT = 10.0          # deadline for conditions that normally hold well within a second
SUBMIT_PERIOD = 0.1     # [s] the controller's drive_command period
T = TypeVar('T')
# A PLC whose ramp generator never leaves 0 m/s: its wheel stands, however long a step takes.
STANDING = replace(PlcConfig.from_config(), a_stop=0.0)


class Rig:
    """An emulated PLC on a pty and a started session on its port; `close()` stops both."""

    def __init__(self, path: Path, clock: Callable[[], float], config: BridgeConfig,
                 on_feedback: Callable[[DriveState, Feedback], None] | None = None,
                 plc_config: PlcConfig | None = None) -> None:
        self.frames: list[CommandFrame] = []                    # as the PLC received them
        self.wheel_at_frames: list[float] = []                  # the wheel's speed then
        self.feedback: list[tuple[DriveState, Feedback]] = []
        self._on_feedback = on_feedback
        self.lines: list[tuple[str, str]] = []
        self.plc = PlcEmulator(link_path=str(path), config=plc_config,
                               on_command=self._on_command)
        self.plc.start()
        self.session = PlcSession(
            self.plc.path, 115200, config,
            self._feedback,
            log=lambda level, message: self.lines.append((level, message)), clock=clock)
        self.session.start()

    def _on_command(self, command: CommandFrame, _t: float) -> None:
        self.wheel_at_frames.append(self.plc.actuators.v)
        self.frames.append(command)

    def _feedback(self, state: DriveState, fb: Feedback) -> None:
        if self._on_feedback is not None:
            self._on_feedback(state, fb)
        self.feedback.append((state, fb))

    def close(self) -> None:
        self.session.stop()
        self.plc.stop()

    def logged(self, text: str) -> int:
        """How many log lines contain `text`."""
        return sum(text in message for _, message in self.lines)

    def until(self, condition: Callable[[], T], what: str,
              command: tuple[float, float] | None = None) -> T:
        """Wait for `condition`; submit `command` (v, delta) at 10 Hz meanwhile.

        That is how the controller publishes drive_command; the 10 Hz are the PLC's (its
        cycle count), which run on whether or not feedback comes.
        """
        every = round(SUBMIT_PERIOD / self.plc.cycle)       # PLC cycles between two set points
        last_submit: int | None = None

        def step() -> None:
            nonlocal last_submit
            if command is not None:
                cycles = self.plc.counters()['cycles']
                if last_submit is None or cycles - last_submit >= every:
                    last_submit = cycles
                    self.session.submit(*command)
            pause()
        return wait_until(condition, what, TIMEOUT, step, lambda: f'log {self.lines}')

    def drive(self, v: float = 0.5, delta: float = 0.2) -> None:
        """Command (v, delta) until the emulated wheel follows."""
        a = self.plc.actuators
        self.until(lambda: self.plc.state is PlcState.ENABLED and abs(a.v - v) < 0.05
                   and abs(a.delta - delta) < 0.01, f'the wheel at {v} m/s, {delta} rad',
                   command=(v, delta))

    def frame(self, index: int) -> CommandFrame:
        """The `index`-th frame the PLC received, once it is there."""
        self.until(lambda: len(self.frames) > index, f'command frame {index}')
        return self.frames[index]


@pytest.fixture
def make_rig(tmp_path: Path) -> Iterator[Callable[..., Rig]]:
    rigs: list[Rig] = []

    def make(clock: Callable[[], float] = time.monotonic, config: BridgeConfig = CONFIG,
             plc_config: PlcConfig | None = None) -> Rig:
        rigs.append(Rig(tmp_path / f'plc{len(rigs)}', clock, config, plc_config=plc_config))
        return rigs[-1]
    yield make
    for rig in rigs:
        rig.close()


@pytest.fixture
def rig(make_rig: Callable[..., Rig]) -> Rig:
    return make_rig()


def test_enable_stays_off_until_the_first_set_point(rig: Rig) -> None:
    rig.until(lambda: len(rig.frames) >= 3, 'fixed-rate frames')
    assert {(c.v, c.delta, c.enable) for c in rig.frames} == {(0.0, 0.0, False)}   # PC-4
    assert rig.plc.state is PlcState.DISABLED
    assert health_reports(rig.session.snapshot())[1].message == \
        'no drive_command yet: PLC kept disabled'


@pytest.mark.parametrize(('timeout', 'expected'), [
    # The shipped command_timeout: braking once older than LATE x 0.3 s (0.21 and 0.28 s, from
    # the measured speed: the rig's wheel stands, STANDING), zero once older than 0.3 s.
    (0.3, [(0.5, 0.2, True)] * 3 + [(0.0, 0.2, True)] * 3),
    (1.0, [(0.5, 0.2, True)] * 6),                          # the config's, not fixed
])
def test_a_stale_set_point_gives_zero_speed_keeping_the_steering_never_earlier(
        make_rig: Callable[..., Rig], timeout: float,
        expected: list[tuple[float, float, bool]]) -> None:
    clock = WorkerClock()
    rig = make_rig(clock, plc_config=STANDING)
    rig.frame(0)                                                    # ENABLE off, at t0
    rig.session.configure(replace(CONFIG, command_timeout=timeout))
    rig.session.submit(0.0, 0.2)                                    # standstill: the re-arm
    assert (rig.frame(1).v, rig.frame(1).enable) == (0.0, True)     # ramp (PC-9) has met it
    clock.advance(0.01)                                             # the immediate-frame gap
    rig.session.submit(0.5, 0.2)                                    # sent at once, age 0
    sent = [rig.frame(2)]
    # Off the 50 ms grid, one frame per step: ages 0.07, 0.14, 0.21, 0.28, then 0.35.
    for index in range(3, 8):
        clock.advance(0.07)
        sent.append(rig.frame(index))
    assert [(round(c.v, 2), c.delta, c.enable) for c in sent] == expected    # PC-2
    assert len(rig.frames) == 8                                     # nothing off the schedule
    snapshot = rig.session.snapshot()
    assert snapshot.command_age == pytest.approx(0.35)
    assert snapshot.stale is (timeout < 0.35)


def test_a_vanished_port_is_reopened_with_doubling_back_off(
        make_rig: Callable[..., Rig]) -> None:
    clock = WorkerClock()
    rig = make_rig(clock)
    rig.frame(0)
    rig.plc.unplug()
    rig.until(lambda: not rig.session.snapshot().connected, 'the port loss')
    errors = rig.session.snapshot().port_errors                     # the failed read
    # From the loss, then from each failed attempt: 0.1 s doubling up to 1 s.
    for gap in (0.1, 0.1, 0.2, 0.4, 0.8, 1.0, 1.0):
        clock.advance(gap - 0.01)
        clock.wait_reads(2)
        assert rig.session.snapshot().port_errors == errors, f'retried before {gap} s'
        clock.advance(0.02)
        clock.wait_reads(2)
        errors += 1
        assert rig.session.snapshot().port_errors == errors, f'no retry after {gap} s'
    assert rig.logged('PLC port down') == 1
    count = len(rig.frames)
    rig.plc.replug()
    clock.advance(1.0)
    rig.until(lambda: rig.session.snapshot().connected, 'the port re-opened')
    assert rig.frame(count).seq == (rig.frames[count - 1].seq + 1) & 0xFF   # frames again
    assert rig.session.snapshot().opens == 2
    assert rig.logged('re-opened') == 1


def test_after_an_emergency_stop_enable_stays_off_until_a_zero_speed_command(rig: Rig) -> None:
    rig.drive(0.5, 0.2)
    rig.plc.set_estop(True)
    rig.until(lambda: rig.session.snapshot().hold is Hold.STOP, 'the stop', command=(0.5, 0.2))
    held_from = len(rig.frames)
    rig.until(lambda: abs(rig.plc.actuators.v) < 1e-3, 'standstill', command=(0.5, 0.2))
    rig.plc.set_estop(False)
    rig.until(lambda: rig.session.snapshot().hold is Hold.AWAIT_ZERO, 'the stop cleared',
              command=(0.5, 0.2))
    more = len(rig.frames) + 6                                      # 0.3 s, 0.5 m/s asked for
    rig.until(lambda: len(rig.frames) > more, 'frames after the release', command=(0.5, 0.2))
    assert rig.plc.state is PlcState.DISABLED                       # latch cleared, not enabled
    assert not any(c.enable for c in rig.frames[held_from:])        # PC-6
    rig.session.submit(0.0, 0.2)
    assert rig.session.snapshot().hold is Hold.NONE
    rig.drive(0.5, 0.2)
    assert rig.session.snapshot().estop_events == 1
    assert rig.logged('EMERGENCY STOP') == 1
    assert rig.logged('ENABLE stays off until a zero-speed drive_command') == 1


def test_a_crc_burst_trip_is_rearmed_without_a_zero_speed_command(rig: Rig) -> None:
    rig.drive(0.5, 0.2)
    start = len(rig.frames)
    rig.plc.corrupt_received(3)                                     # line noise at the PLC
    rig.until(lambda: rig.plc.counters()['crc_burst_trips'], 'the trip', command=(0.5, 0.2))
    rig.drive(0.5, 0.2)                                             # PC-5: back by itself
    assert any(not c.enable for c in rig.frames[start:])            # the latch was cleared
    snapshot = rig.session.snapshot()
    assert (snapshot.crc_burst_trips, snapshot.hold) == (1, Hold.NONE)
    assert rig.logged('PLC link trip') == 1 and rig.logged('PLC re-armed') == 1
    assert rig.logged('PLC fault: CRC_BURST') == 1


def test_a_watchdog_trip_while_the_port_was_gone_is_rearmed_when_it_returns(rig: Rig) -> None:
    rig.drive()
    rig.plc.unplug()
    rig.until(lambda: rig.plc.watchdog_tripped and not rig.session.snapshot().connected,
              'the PLC watchdog and the port loss', command=(0.5, 0.2))
    assert health_reports(rig.session.snapshot())[0].level == ERROR
    rig.plc.replug()
    rig.drive()                                                     # re-opened, re-armed
    snapshot = rig.session.snapshot()
    assert (snapshot.opens, snapshot.watchdog_trips) == (2, 1)
    assert rig.logged('PLC port down') == rig.logged('re-opened') == 1
    assert rig.logged('PLC watchdog tripped') == 1


def test_stop_sends_zero_speed_with_enable_off_then_closes_the_port(rig: Rig) -> None:
    rig.drive(0.5, 0.3)
    assert rig.session.stop() is True
    last = rig.until(lambda: rig.frames[-1] if not rig.frames[-1].enable else None,
                     'the last frame')
    assert (last.v, last.delta, last.enable) == (0.0, 0.3, False)  # PC-7
    assert rig.plc.state is PlcState.DISABLED                       # stopped, not tripped
    rig.until(lambda: abs(rig.plc.actuators.v) < 1e-3, 'standstill')
    assert not rig.session.snapshot().connected
    assert rig.logged('sent zero speed with ENABLE off') == 1
    assert rig.plc.counters()['watchdog_trips'] == 0


def test_stop_with_the_port_gone_says_that_no_last_frame_went_out(rig: Rig) -> None:
    rig.drive()
    rig.plc.unplug()
    rig.until(lambda: not rig.session.snapshot().connected, 'the port loss')
    assert rig.session.stop() is False
    assert rig.logged('no last frame sent') == 1


def test_a_silent_plc_is_reported_once_and_so_is_its_return(rig: Rig) -> None:
    rig.drive()
    rig.plc.set_silent(True)
    snapshot = rig.until(lambda: (s := rig.session.snapshot()).feedback_down and s,
                         'the feedback timeout', command=(0.5, 0.2))
    assert snapshot.feedback_age > CONFIG.feedback_timeout
    link, _, plc = health_reports(snapshot)
    assert (link.level, plc.level) == (ERROR, STALE)
    assert rig.plc.state is PlcState.ENABLED                        # commands kept coming
    rig.plc.set_silent(False)
    rig.until(lambda: not rig.session.snapshot().feedback_down, 'feedback again',
              command=(0.5, 0.2))
    assert rig.logged('no feedback from the PLC for 0.2 s') == 1
    assert rig.logged('PLC feedback resumed') == 1


def test_crc_errors_and_garbage_are_counted_and_logged_once_per_episode(rig: Rig) -> None:
    rig.drive()
    rig.session.snapshot()                                          # the report before
    seq = rig.feedback[-1][1].seq
    rig.plc.inject_garbage()
    rig.plc.inject_bad_crc(3)
    # The three corrupted frames come next; a good one after them ends the wait.
    rig.until(lambda: (rig.feedback[-1][1].seq - seq) & 0xFF > 4, 'feedback after the faults',
              command=(0.5, 0.2))
    first = rig.session.snapshot()
    assert first.crc_errors >= 3 and first.garbage_bytes > 0
    assert (first.new_crc_errors, first.new_garbage_bytes) == (first.crc_errors,
                                                               first.garbage_bytes)
    assert health_reports(first)[0].level == WARN
    assert rig.logged('CRC errors on the PLC feedback') == 1
    assert rig.logged('garbage bytes on the PLC link') == 1
    quiet = rig.session.snapshot()                                  # nothing new: episode over
    assert (quiet.new_crc_errors, quiet.new_garbage_bytes) == (0, 0)
    assert health_reports(quiet)[0].message == 'link up'
    rig.plc.inject_bad_crc(1)
    rig.until(lambda: rig.logged('CRC errors on the PLC feedback') == 2, 'the next episode',
              command=(0.5, 0.2))
    assert rig.plc.state is PlcState.ENABLED


def test_feedback_comes_out_as_a_drive_state_with_the_encoder_scaling(rig: Rig) -> None:
    rig.drive(0.5, 0.2)
    rig.until(lambda: abs(rig.plc.actuators.v) < 1e-4, 'standstill', command=(0.0, 0.2))
    count = len(rig.feedback)
    rig.until(lambda: len(rig.feedback) > count + 1, 'feedback at standstill',
              command=(0.0, 0.2))
    for state, fb in rig.feedback:
        assert (state.v, state.delta, state.delta_rate) == (fb.v, fb.delta, fb.delta_rate)
        assert state.wheel_angle == pytest.approx(
            2.0 * math.pi * fb.drive_count / CONFIG.drive_counts_per_rev)
    state, _ = rig.feedback[-1]
    assert state.wheel_angle > 0.1                                  # it rolled forward
    assert state.wheel_angle == pytest.approx(rig.plc.actuators.wheel_angle, abs=1e-3)
    assert abs(rig.session.snapshot().steer_mismatch) < 1e-3


def test_commands_are_refused_by_kind_never_clipped_and_logged_once_per_kind(rig: Rig) -> None:
    joints, nan = CONFIG.joints, math.nan
    steer, drive = joints.steering, joints.traction
    unreadable = [                                                  # what read_command refuses
        ([steer, drive], [0.1], [nan, 2.0]),
        ([drive], [nan], [2.0]),
        ([steer, 'wheel'], [0.1, nan], [nan, 2.0]),
        ([steer, drive], [nan, nan], [nan, 2.0]),
    ]
    for arrays in unreadable:
        with pytest.raises(JointStateRefused) as refused:
            joints.read_command(*arrays)
        rig.session.refuse(refused.value)
    for v, delta in ((2.0, 0.1), (-1.6, 0.1), (0.3, 1.6)):
        rig.session.submit(v, delta)
    at_limits = joints.read_command(*joints.command(CONFIG.v_max, -CONFIG.delta_max))
    rig.session.submit(*at_limits)
    rig.until(lambda: rig.frames and rig.frames[-1].enable, 'the accepted set point')
    # Before it ENABLE off; after it the set point (ramped up from standstill, PC-9), or zero
    # speed once it is stale: nothing of the refused ones.
    assert all((c.v, c.delta) == (0.0, 0.0) if not c.enable else
               c.delta == -1.5708 and 0.0 <= c.v <= 1.5 for c in list(rig.frames))
    snapshot = rig.session.snapshot()
    assert snapshot.refused == {'malformed': 2, 'unknown_joint': 1, 'not_finite': 1,
                                'out_of_range': 3}
    assert (snapshot.accepted, snapshot.new_refused) == (1, 7)
    assert snapshot.last_refusal.startswith('out_of_range: v_d 0.3000 m/s')
    assert health_reports(snapshot)[1].level == WARN
    for kind in snapshot.refused:
        assert rig.logged(f'drive_command refused ({kind})') == 1
    assert rig.plc.counters()['refused'] == 0                       # the PLC saw none


@pytest.mark.parametrize(('v', 'delta', 'refused'), [
    (CONFIG.v_max / CONFIG.joints.wheel_radius * CONFIG.joints.wheel_radius,
     CONFIG.delta_max, False),                                      # rounding of omega r_r
    (-CONFIG.v_max, -CONFIG.delta_max, False),
    (CONFIG.v_max + 1e-6, 0.0, True),
    (0.0, -CONFIG.delta_max - 1e-6, True),
])
def test_the_limits_refuse_beyond_with_only_rounding_slack(v: float, delta: float,
                                                            refused: bool) -> None:
    if refused:
        with pytest.raises(JointStateRefused) as refusal:
            check_limits(v, delta, CONFIG)
        assert refusal.value.kind == 'out_of_range'
    else:
        check_limits(v, delta, CONFIG)


def test_the_reports_of_a_healthy_link_are_ok(rig: Rig) -> None:
    rig.drive()
    assert [r.level for r in health_reports(rig.session.snapshot())] == [OK, OK, OK]


def test_a_worker_error_is_reported_and_enable_stays_off_until_a_zero_speed_command(
        tmp_path: Path) -> None:
    failures = [RuntimeError('a bug in the feedback path')]

    def on_feedback(state: DriveState, fb: Feedback) -> None:
        if failures:
            raise failures.pop()

    rig = Rig(tmp_path / 'plc', time.monotonic, CONFIG, on_feedback)   # failing once
    try:
        rig.until(lambda: rig.logged('worker error') == 1, 'the error to be logged')
        assert rig.logged('RuntimeError: a bug in the feedback path') == 1
        snapshot = rig.until(lambda: (s := rig.session.snapshot()).connected and s, 'the port')
        assert snapshot.internal_errors == 1 and 'a bug' in snapshot.last_internal_error
        assert snapshot.hold is Hold.AWAIT_ZERO
        first = len(rig.frames)
        rig.until(lambda: len(rig.frames) > first + 5, 'frames again', command=(0.5, 0.1))
        assert not any(f.enable or f.v for f in rig.frames[first:])   # no drive after it
        rig.until(lambda: rig.frames[-1].enable, 'ENABLE on', command=(0.0, 0.1))
        rig.drive(0.5, 0.1)                                          # and on again
    finally:
        rig.close()


def wheel_speeds(rig: Rig) -> list[float]:
    """From now on, the emulated wheel's speed of every PLC cycle (mean over the cycle)."""
    speeds: list[float] = []
    rig.plc.on_step = lambda v, _delta, _h: speeds.append(v)
    return speeds


def max_rate(speeds: list[float], cycle: float) -> float:
    """The largest |dv/dt| [m/s^2] between consecutive PLC cycles."""
    return max(abs(b - a) / cycle for a, b in itertools.pairwise(list(speeds)))


def test_after_a_link_trip_the_set_point_is_ramped_up_from_the_wheel_not_stepped(
        rig: Rig) -> None:
    # The finding: on re-arm the controller's set point went out at once, whatever the wheel.
    speeds = wheel_speeds(rig)
    rig.drive(0.7, 0.0)
    start = len(rig.frames)
    rig.plc.corrupt_received(3)                                     # a CRC-burst trip
    rig.until(lambda: not all(c.enable for c in rig.frames[start:]), 'ENABLE off (PC-5)',
              command=(0.7, 0.0))
    rig.until(lambda: rig.frames[-1].v == 0.7 and not rig.session.snapshot().ramping,
              're-armed and the ramp back at the set point', command=(0.7, 0.0))
    after = list(rig.frames[start:])
    rearm = max(i for i, c in enumerate(after) if not c.enable) + 1
    ramp = [c.v for c in after[rearm:]]
    # The PLC was ramping down (PLC-15) when the PC re-armed: it starts where the wheel was.
    assert 0.2 < ramp[0] < 0.65
    period = 1.0 / CONFIG.send_rate
    assert all(0.0 <= b - a <= CONFIG.a_max * period + 1e-3         # PC-9 (+ 1 mm/s LSB)
               for a, b in itertools.pairwise(ramp))
    assert ramp[-1] == 0.7
    assert max_rate(speeds, rig.plc.cycle) <= 1.6                   # the truck's figure
    print(f'CRC trip at 0.7 m/s: re-armed at {ramp[0]:.3f} m/s, ramped in {len(ramp)} frames, '
          f'max wheel acceleration {max_rate(speeds, rig.plc.cycle):.2f} m/s^2')


def test_a_blocked_drive_command_stops_under_control_and_needs_a_zero_speed_command(
        rig: Rig) -> None:
    speeds = wheel_speeds(rig)
    rig.drive(0.4, 0.1)
    start = len(rig.frames)
    rig.session.block('2 publishers on /drive_command: /intruder (gid 01.02)')
    rig.until(lambda: abs(rig.plc.actuators.v) < 1e-3, 'standstill')
    stop, wheel = list(rig.frames[start:]), list(rig.wheel_at_frames[start:])
    assert all(c.enable for c in stop)                              # a ramp, not ENABLE off
    # Each frame slews toward zero from the sent speed or the wheel's measured one, whichever
    # is slower (plc.ramp.stop_start): never more than one step of fault_deceleration below
    # both. The measured speed is the last feedback's, at or above the wheel's now.
    step = CONFIG.fault_deceleration / CONFIG.send_rate
    for k in range(1, len(stop)):
        assert stop[k].v >= min(stop[k - 1].v, wheel[k]) - step - 1e-3, (k, stop[k].v)
    assert any(a.v - b.v > 0.5 * step for a, b in itertools.pairwise(stop))   # it ramps
    assert stop[-1].v == 0.0 and max_rate(speeds, rig.plc.cycle) <= 1.6
    snapshot = rig.session.snapshot()
    command = health_reports(snapshot)[1]
    assert command.level == ERROR and '/intruder (gid 01.02)' in command.message
    assert command.values['blocked'] == snapshot.blocked
    rig.session.submit(0.4, 0.1)                                    # not taken while blocked
    rig.session.block('2 publishers on /drive_command: /intruder (gid 01.02)')
    rig.session.block('')                                           # the intruder has left
    assert rig.session.snapshot().hold is Hold.AWAIT_ZERO
    held_from = len(rig.frames)
    rig.until(lambda: len(rig.frames) > held_from + 4, 'frames after the block',
              command=(0.4, 0.1))
    # No restart by itself (a frame sent before the block cleared may arrive after `held_from`).
    assert not any(c.enable for c in rig.frames[held_from + 2:])
    rig.session.submit(0.0, 0.1)
    rig.drive(0.4, 0.1)
    assert rig.logged('drive_command blocked: 2 publishers') == 1
    assert rig.logged('drive_command block cleared') == 1
    assert 'blocked' not in health_reports(rig.session.snapshot())[1].values
