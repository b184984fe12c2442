"""A PLC on a pseudo-terminal that behaves as docs/plc-protocol.md requires. No ROS.

It decodes command frames, runs the plant's inner loop (`plant.Actuators`: the PD loops
(25)-(26), motors, friction) at 100 Hz in real time in a background thread, sends a feedback
frame every 40 ms, enforces the 200 ms watchdog, the CRC-burst trip and the range checks, and
can inject faults. The speed set point reaches the PD loop through the drive's ramp generator
(|dv/dt| <= A_STOP, PLC-15), so trips and ENABLE off are category-1 stops; only the e-stop
chain (category 0, in hardware) bypasses it. `on_step(v_mean, delta_mean, h)` is called after
every actuator step, so a plant simulator can move the truck body in lock-step.

    python -m forklift_nav.plc_emulator --link /tmp/plc     # then point the bridge at /tmp/plc
"""
from __future__ import annotations

import argparse
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
import enum
import math
from pathlib import Path
import threading
import time
from typing import Any

from forklift_nav.core.limits import slew
from forklift_nav.plc.parameters import PLC_BRIDGE
from forklift_nav.plc.protocol import (
    ANGLE_SCALE,
    CommandFrame,
    CRC_BURST_COUNT,
    CRC_BURST_WINDOW,
    decode_command,
    encode_feedback,
    Fault,
    Feedback,
    FEEDBACK_PERIOD,
    FrameParser,
    RATE_SCALE,
    Reject,
    saturate,
    SPEED_SCALE,
    StatusBits,
    TYPE_COMMAND,
    WATCHDOG_TIMEOUT,
    wrap_int32,
)
from forklift_nav.plc.ramp import A_STOP
from forklift_nav.ports.pty_device import PtyServer
from forklift_nav.sim.plant import Actuators, PlantParams

StepHook = Callable[[float, float, float], None]
CommandHook = Callable[[CommandFrame, float], None]


class PlcState(enum.Enum):
    """The PLC's state machine (docs/plc-protocol.md, section 5.3)."""

    DISABLED = 'disabled'
    ENABLED = 'enabled'
    TRIPPED = 'tripped'


@dataclass(frozen=True)
class PlcConfig:
    """What the PLC programmer configures: limits [m/s, rad, m/s^2] and encoder scaling."""

    v_max: float
    delta_max: float
    drive_counts_per_rev: float
    steer_counts_per_rad: float
    a_stop: float = A_STOP          # [m/s^2] the ramp generator's |dv_sp/dt| (PLC-15)

    @classmethod
    def from_config(cls, path: Path | str | None = None) -> PlcConfig:
        """The values the bridge gets from a params file, so that both ends agree."""
        p = PLC_BRIDGE.resolve(path)
        return cls(float(p['limits.v_max']), float(p['limits.delta_max']),
                   float(p['encoder.drive_counts_per_rev']),
                   float(p['encoder.steer_counts_per_rad']),
                   float(p['limits.fault_deceleration']))


class PlcEmulator(PtyServer):
    """The PLC of docs/plc-protocol.md behind a pty; `path` is the port the bridge opens.

    Use as a context manager, or `start()` / `stop()` (which also releases the pty).
    `actuators` must be a scalar `Actuators`; the default is the shipped plant.
    State for tests: `state`, `fault`, `reject`, `watchdog_tripped`, `last_command` (last
    accepted), `last_valid_rx` and `trip_time` (monotonic s), `setpoint` (the state
    machine's), `drive_setpoint` (after the ramp, what the PD loop tracks), `counters()`.
    """

    def __init__(self, actuators: Actuators | None = None, link_path: str | None = None,
                 on_step: StepHook | None = None, *, config: PlcConfig | None = None,
                 on_command: CommandHook | None = None) -> None:
        self.actuators = actuators if actuators is not None else Actuators(
            PlantParams.from_config())
        self.config = config if config is not None else PlcConfig.from_config()
        self.cycle = self.actuators.p.inner_period
        self.on_step = on_step
        self.on_command = on_command
        self._feedback_every = max(1, round(FEEDBACK_PERIOD / self.cycle))
        self._v_max_q = round(self.config.v_max * SPEED_SCALE)
        self._delta_max_q = round(self.config.delta_max * ANGLE_SCALE)
        super().__init__(link_path, 'plc_emulator')
        self._parser = FrameParser([TYPE_COMMAND])
        self._lock = threading.RLock()

        self.state = PlcState.DISABLED
        self.fault = Fault.NONE
        self.reject = Reject.NONE
        self.watchdog_tripped = False
        self.last_command: CommandFrame | None = None
        self.last_valid_rx: float | None = None
        self.trip_time: float | None = None
        self._v_sp = 0.0
        self._v_ramp = 0.0              # [m/s] the ramp generator's output
        self._ramp_step = self.config.a_stop * self.cycle
        self._delta_sp = 0.0
        self._v_measured = 0.0
        self._crc_times: deque[float] = deque()
        self._feedback_seq = 0
        # Inputs and injected faults.
        self._estop = False
        self._manual = False
        self._drive_fault = Fault.NONE
        self._silent = False
        self._bad_crc = 0
        self._corrupt_rx = 0
        self._garbage = bytearray()
        self._counts = {'cycles': 0, 'overruns': 0, 'accepted': 0, 'refused': 0,
                        'watchdog_trips': 0, 'crc_burst_trips': 0, 'estop_trips': 0,
                        'fault_trips': 0, 'feedback_sent': 0, 'feedback_dropped': 0}

    # -- fault injection and inputs -------------------------------------------------------

    def inject_garbage(self, data: bytes = bytes(range(0x9F, 0xB0)) * 3) -> None:
        """Send these bytes between two feedback frames (the default holds start bytes)."""
        with self._lock:
            self._garbage += data

    def inject_bad_crc(self, count: int = 1) -> None:
        """Corrupt the CRC of the next `count` feedback frames."""
        with self._lock:
            self._bad_crc += count

    def corrupt_received(self, count: int = 1) -> None:
        """Flip a bit in the next `count` received chunks: line noise on the PLC's input."""
        with self._lock:
            self._corrupt_rx += count

    def set_silent(self, silent: bool) -> None:
        """Stop (or resume) sending feedback; the PLC keeps receiving and controlling."""
        with self._lock:
            self._silent = silent

    def set_estop(self, pressed: bool) -> None:
        """Open (True) or close the emergency-stop chain."""
        with self._lock:
            self._estop = pressed

    def set_manual(self, manual: bool) -> None:
        """Turn the operator's mode switch to manual (True) or automatic."""
        with self._lock:
            self._manual = manual

    def set_drive_fault(self, fault: Fault) -> None:
        """Raise a PLC-internal fault (DRIVE ... STEERING_ENCODER), or clear it with NONE."""
        with self._lock:
            self._drive_fault = Fault(fault)

    def unplug(self) -> None:
        """Unplug the serial cable (the pty disappears)."""
        self._worker.call(self._device.unplug, timeout=2.0)

    def replug(self) -> None:
        """Plug it back in (a new pty behind the same link path)."""
        def plug() -> None:
            self._device.replug()
            self._parser.reset()
        self._worker.call(plug, timeout=2.0)

    # -- observation --------------------------------------------------------------------

    @property
    def setpoint(self) -> tuple[float, float]:
        """The (v, delta) set point of the state machine (5.3), before the speed ramp."""
        with self._lock:
            return self._effective_setpoint()

    @property
    def drive_setpoint(self) -> tuple[float, float]:
        """The (v, delta) set point the PD loops track now: the speed after the ramp."""
        with self._lock:
            return self._v_ramp, self._delta_sp

    def counters(self) -> dict[str, int]:
        """Event counters, including the receive parser's."""
        with self._lock:
            return dict(self._counts, frames=self._parser.frames,
                        crc_errors=self._parser.crc_errors,
                        garbage_bytes=self._parser.garbage_bytes)

    # -- the PLC ------------------------------------------------------------------------

    def _serve(self) -> None:
        worker = self._worker
        next_tick = time.monotonic()
        while not worker.stopping:
            worker.run_calls()
            data = self._device.read(max(0.0, next_tick - time.monotonic()), worker.wake_fd)
            worker.drain()
            if data:
                self._receive(data, time.monotonic())
            now = time.monotonic()
            if self._device.is_present and now - next_tick > self.cycle:
                # Held up (a loaded machine): take the frames that came meanwhile before the
                # cycles are caught up, or the watchdog would judge those cycles without them.
                late = self._device.read(0.0)
                if late:
                    self._receive(late, now)
            if now - next_tick > 1.0:                  # far behind (machine stalled): resync
                self._counts['overruns'] += 1
                next_tick = now
            while next_tick <= now:
                self._step(next_tick)
                next_tick += self.cycle

    def _receive(self, data: bytes, t: float) -> None:
        with self._lock:
            if self._corrupt_rx > 0:
                self._corrupt_rx -= 1
                data = data[:-1] + bytes((data[-1] ^ 0x01,))
            crc_before = self._parser.crc_errors
            frames = self._parser.feed(data)
            for _ in range(self._parser.crc_errors - crc_before):
                self._crc_error(t)
            for frame in frames:
                self._command(decode_command(frame), t)

    def _crc_error(self, t: float) -> None:
        times = self._crc_times
        times.append(t)
        while times and t - times[0] > CRC_BURST_WINDOW:
            times.popleft()
        if len(times) >= CRC_BURST_COUNT and self.state is PlcState.ENABLED:
            self._trip(Fault.CRC_BURST, t)

    def _check(self, cmd: CommandFrame) -> Reject:
        if cmd.reserved:
            return Reject.FLAGS
        if abs(round(cmd.v * SPEED_SCALE)) > self._v_max_q:
            return Reject.SPEED
        if abs(round(cmd.delta * ANGLE_SCALE)) > self._delta_max_q:
            return Reject.STEERING
        return Reject.NONE

    def _command(self, cmd: CommandFrame, t: float) -> None:
        if self.on_command is not None:
            self.on_command(cmd, t)
        self.reject = self._check(cmd)
        if self.reject is not Reject.NONE:
            # Refused: nothing of it is applied, the watchdog is not fed, the wheel brakes.
            self._counts['refused'] += 1
            self._v_sp = 0.0
            return
        self._counts['accepted'] += 1
        self.last_command = cmd
        self.last_valid_rx = t
        if self.state is PlcState.TRIPPED:
            if not cmd.enable and not self._estop and self._drive_fault is Fault.NONE:
                self.state, self.fault = PlcState.DISABLED, Fault.NONE
                self.watchdog_tripped = False
            return
        if cmd.enable and not self._manual:
            self.state = PlcState.ENABLED
            self._v_sp, self._delta_sp = cmd.v, cmd.delta
        else:
            self.state = PlcState.DISABLED
            self._v_sp = 0.0

    def _trip(self, fault: Fault, t: float) -> None:
        if self.state is PlcState.TRIPPED:
            return                                      # the first cause is kept
        self.state, self.fault, self.trip_time = PlcState.TRIPPED, fault, t
        self._v_sp = 0.0
        key = {Fault.WATCHDOG: 'watchdog_trips', Fault.CRC_BURST: 'crc_burst_trips',
               Fault.ESTOP: 'estop_trips'}.get(fault, 'fault_trips')
        self._counts[key] += 1
        if fault is Fault.WATCHDOG:
            self.watchdog_tripped = True

    def _effective_setpoint(self) -> tuple[float, float]:
        if self.state is PlcState.ENABLED:
            return self._v_sp, self._delta_sp
        return 0.0, self._delta_sp                      # brake, hold the steering

    def _step(self, t: float) -> None:
        with self._lock:
            if self._estop:
                self._trip(Fault.ESTOP, t)
            if self._drive_fault is not Fault.NONE:
                self._trip(self._drive_fault, t)
            if self._manual and self.state is PlcState.ENABLED:
                self.state = PlcState.DISABLED
            if (self.state is PlcState.ENABLED and self.last_valid_rx is not None
                    and t - self.last_valid_rx >= WATCHDOG_TIMEOUT):
                self._trip(Fault.WATCHDOG, t)
            v_sp, delta_sp = self._effective_setpoint()
            if self._estop:
                # Category 0: the chain cuts the drive in hardware, past the ramp generator.
                self._v_ramp = 0.0
            else:
                # The drive's ramp generator (PLC-15): every change of speed, trips and
                # ENABLE off included, at most A_STOP; a trip is immediate in onset only.
                self._v_ramp = slew(self._v_ramp, v_sp, self._ramp_step)
            v_mean, delta_mean = self.actuators.step(self._v_ramp, delta_sp)
            self._v_measured = v_mean
            self._counts['cycles'] += 1
            if self.on_step is not None:
                self.on_step(v_mean, delta_mean, self.cycle)
            if self._garbage:
                self._device.write(bytes(self._garbage), timeout=0.0)
                self._garbage.clear()
            if self._counts['cycles'] % self._feedback_every == 0 and not self._silent:
                self._send_feedback()

    def _status(self) -> int:
        status = StatusBits(0)
        if self.state is PlcState.ENABLED:
            status |= StatusBits.ENABLED
        if self._estop:
            status |= StatusBits.ESTOP
        if self._manual:
            status |= StatusBits.MANUAL
        if self.fault is not Fault.NONE:
            status |= StatusBits.FAULT
        if self.watchdog_tripped:
            status |= StatusBits.WATCHDOG
        return int(status)

    def _send_feedback(self) -> None:
        a, cfg = self.actuators, self.config
        last_seq = self.last_command.seq if self.last_command is not None else 0
        frame = encode_feedback(Feedback(
            seq=self._feedback_seq, cmd_seq=last_seq, status=self._status(),
            fault=int(self.fault), reject=int(self.reject),
            v=saturate(self._v_measured, SPEED_SCALE), delta=saturate(a.delta, ANGLE_SCALE),
            delta_rate=saturate(a.delta_rate, RATE_SCALE),
            drive_count=wrap_int32(round(a.wheel_angle / (2.0 * math.pi)
                                         * cfg.drive_counts_per_rev)),
            steer_count=wrap_int32(round(a.delta * cfg.steer_counts_per_rad)),
            crc_errors=self._parser.crc_errors & 0xFFFF))
        self._feedback_seq = (self._feedback_seq + 1) & 0xFF
        if self._bad_crc > 0:
            self._bad_crc -= 1
            frame = frame[:-1] + bytes((frame[-1] ^ 0xFF,))
        # Nobody listening fills the pty; a UART would just send, so never wait for a reader.
        if self._device.write(frame, timeout=0.0):
            self._counts['feedback_sent'] += 1
        else:
            self._counts['feedback_dropped'] += 1


def _describe(plc: PlcEmulator) -> str:
    c = plc.counters()
    a: Any = plc.actuators
    return (f'{plc.state.value:8s} fault={plc.fault.name} v={a.v:+.3f} m/s '
            f'delta={a.delta:+.4f} rad accepted={c["accepted"]} refused={c["refused"]} '
            f'crc={c["crc_errors"]} watchdog_trips={c["watchdog_trips"]}')


def main(argv: list[str] | None = None) -> None:
    """Run an emulated PLC on a pty until Ctrl-C, printing its state once a second."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--link', default='/tmp/plc',
                        help='symlink to the pty, for the bridge\'s port (default /tmp/plc)')
    args = parser.parse_args(argv)
    with PlcEmulator(link_path=args.link) as plc:
        print(f'PLC emulator on {plc.path} -> {plc.pty_name}', flush=True)
        try:
            while True:
                time.sleep(1.0)
                print(_describe(plc), flush=True)
        except KeyboardInterrupt:
            pass

