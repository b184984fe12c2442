"""`ClosedLoop`: the one loop of every simulated drive, a NAV200 fix at a time.

At outer sample k (at `sample_time(k)`) each truck's fix (`Truck.measure`, plus a
`Disturbance` if one is given) goes to its brain, and the command the brain returns is held
over the sample's PLC cycles (`sample_steps`). A brain is a bare controller
(`ControllerBrain`: the fix with the wheel odometry at it) or the node's supervisor
(`SupervisorBrain`: the stamped fix, and every `FEEDBACK_PERIOD` of the inner loop the PLC's
feedback, both in the order the configuration_controller node gets them). The `Truck` is one
truck or a batch; per truck the loop keeps the path length, the direction switches (sign
flips of v cos(delta)), the time in each controller mode, when the controller first said
`reached`, when the TRUE pose last entered the goal's tolerance, and over a pallet entry
(from the first `entering` sample on) the TRUE pose's largest lateral offset from the goal's
axis and heading error, with the trace of the offset against the distance to go.

`sim.scenario`, `sim.montecarlo`, benchmarks/core_speed.py, benchmarks/bags.py and the tests'
bag fixtures (test/bag_fixtures.py) all drive it.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from forklift_nav.core.controller import Mode
from forklift_nav.core.drive_joints import DriveState
from forklift_nav.core.geometry import Pose2D, yaw_to_quaternion
from forklift_nav.core.supervisor import Supervisor
from forklift_nav.sim.plant import Truck

__all__ = [
    'FEEDBACK_PERIOD',
    'SWITCH_DEADBAND',
    'ClosedLoop',
    'ControllerBrain',
    'Disturbance',
    'LoopSample',
    'SupervisorBrain',
    'sample_steps',
    'sample_time',
]

FEEDBACK_PERIOD = 0.04   # [s] the PLC's feedback frames (docs/plc-protocol.md, PLC-5)
SWITCH_DEADBAND = 0.01   # [m/s] of v cos(delta): slower motion is no direction

Fix = tuple[float, float, float]
FloatArray = npt.NDArray[np.float64]
# Offsets (3 x active trucks: x, y [m], theta [rad] in `map`) added to the fixes at sample
# time t; `active` indexes the trucks still simulated, `truck` is the batch's plant and the
# brains are those of the active trucks.
Disturbance = Callable[[float, np.ndarray, Truck, Sequence[Any]], np.ndarray]


def sample_steps(k: int, period: float, inner_rate: float) -> int:
    """PLC cycles from outer sample k to sample k + 1.

    T need not be a whole number of cycles (0.125 s at 100 Hz is 12.5): sample k falls on the
    cycle nearest k T, so the samples are 12 and 13 cycles apart and the simulated time keeps
    up with k T instead of losing 5 ms a sample.
    """
    return round((k + 1) * period * inner_rate) - round(k * period * inner_rate)


def sample_time(k: int, period: float, inner_rate: float) -> float:
    """The simulated time of outer sample k [s]: on the PLC cycle nearest k T."""
    return round(k * period * inner_rate) / inner_rate


class ControllerBrain:
    """A bare controller: each fix with the truck's wheel odometry, no feedback, no checks."""

    def __init__(self, controller: Any) -> None:
        self.controller = controller
        self.status: Any = None              # the last `ControllerStatus` (mode, command, nav)

    def set_goal(self, goal: Sequence[float]) -> bool:
        """Drive to (x, y, theta) in `map`."""
        self.controller.set_goal(Pose2D(*goal))
        return True

    def on_fix(self, fix: Fix, odometry: Fix, stamp_ns: int, now: float,
               dt: float | None) -> tuple[float, float]:
        """The command (v_d, delta_d) for one fix; `dt` since the last one (None: first)."""
        self.status = self.controller.step(Pose2D(*fix), dt, Pose2D(*odometry))
        v_d, delta_d = self.status.command
        return v_d, delta_d

    @property
    def mode(self) -> Mode:
        """The controller's mode."""
        mode: Mode = self.controller.mode
        return mode

    def on_feedback(self, state: DriveState, stamp_ns: int, now: float) -> None:
        """A bare controller reads the odometry from the truck, not the PLC's frames."""


class SupervisorBrain:
    """The node's `Supervisor`: stamped fixes in `map` and the PLC's feedback frames."""

    def __init__(self, supervisor: Supervisor) -> None:
        self.supervisor = supervisor
        self.first_fault_at = math.nan       # [s] the fix at which a fault was first seen
        self.first_fault = ''                # what it said

    @property
    def controller(self) -> Any:
        """The supervised controller."""
        return self.supervisor.controller

    @property
    def mode(self) -> Mode:
        """The truck's mode as the supervisor reports it (stopped by fault, or the phase's)."""
        return self.supervisor.mode

    def set_goal(self, goal: Sequence[float]) -> bool:
        """Send (x, y, theta) in `map` as a goal message would; whether it was accepted."""
        accepted, _why = self.supervisor.on_goal('map', (goal[0], goal[1], 0.0),
                                                 yaw_to_quaternion(goal[2]))
        return accepted

    def on_fix(self, fix: Fix, odometry: Fix, stamp_ns: int, now: float,
               dt: float | None) -> tuple[float, float]:
        """The command for one fix stamped `stamp_ns` that arrived at `now` [s]."""
        x, y, theta = fix
        command = self.supervisor.on_pose('map', x, y, yaw_to_quaternion(theta), now, stamp_ns)
        if command is None:          # a simulated fix is finite, planar and in `map`
            raise RuntimeError(f'the supervisor refused the fix {fix} at {now} s')
        if self.supervisor.faults and math.isnan(self.first_fault_at):
            self.first_fault_at, self.first_fault = now, self.supervisor.fault
        return command.v, command.delta

    def on_feedback(self, state: DriveState, stamp_ns: int, now: float) -> None:
        """One `drive_feedback` frame, received when it is measured."""
        self.supervisor.on_feedback(state, stamp_ns, now)


Brain = ControllerBrain | SupervisorBrain


@dataclass
class LoopSample:
    """One outer sample of the active trucks: the fixes, the commands, the feedback after."""

    k: int
    t: float                               # [s] of the fix, from the loop's start
    stamp_ns: int                          # the fix's stamp
    active: np.ndarray                     # the trucks simulated in it (indices)
    fixes: tuple[list[float], list[float], list[float]]
    true_pose: tuple[Any, Any, Any]        # at the fix
    wheel: tuple[Any, Any]                 # (v, delta) of the drive wheel at the fix
    command: tuple[FloatArray, FloatArray]
    feedback: list[tuple[int, int, DriveState]] = field(default_factory=list)  # (ns, truck, state)


class ClosedLoop:
    """The trucks of one `Truck` (one truck or a batch) under their brains, sample by sample.

    `t0_ns` is the stamp of time 0; a fix stamped t arrives at t + `arrival_delay`.
    `record_feedback` keeps the frames each sample fed to the brains (`LoopSample.feedback`).
    """

    def __init__(self, truck: Truck, brains: Sequence[Brain], period: float, *,
                 t0_ns: int = 0, arrival_delay: float = 0.0,
                 disturb: Disturbance | None = None, record_feedback: bool = False) -> None:
        n = 1 if truck.n is None else truck.n
        if len(brains) != n:
            raise ValueError(f'{len(brains)} brains for {n} trucks')
        self.truck = truck
        self.brains = list(brains)
        self.period = period
        self.rate = truck.p.inner_rate
        self.t0_ns = t0_ns
        self.delay_ns = round(arrival_delay * 1e9)
        self.disturb = disturb
        self.record_feedback = record_feedback
        self._feedback_every = round(FEEDBACK_PERIOD * self.rate)
        config = brains[0].controller.config
        self.tolerance = (config.xy_tolerance, config.yaw_tolerance)
        self.active = np.arange(n)
        self.k = 0
        self._dt: float | None = None       # since the last sample: none before the first
        self.goals = np.full((n, 3), np.nan)
        self.command = (np.zeros(n), np.zeros(n))
        self.path_length = np.zeros(n)
        self.direction_switches = np.zeros(n, dtype=int)
        self._last_sign = np.zeros(n)
        self.reached_at = np.full(n, np.nan)      # [s] the first sample saying reached
        self.entered_at = np.full(n, np.nan)      # [s] the true pose's last entry: NaN outside
        self.mode_times: list[dict[str, float]] = [{} for _ in range(n)]
        self.xy_error, self.yaw_error = np.full(n, np.nan), np.full(n, np.nan)
        self.entering = np.zeros(n, dtype=bool)       # a pallet entry has begun
        self.entry_lateral = np.full(n, np.nan)       # [m] largest |offset| from the axis
        self.entry_heading = np.full(n, np.nan)       # [rad] largest |heading error|
        # Per sample with trucks in an entry: (their indices, distance to go, offset) [m].
        self.entry_trace: list[tuple[np.ndarray, FloatArray, FloatArray]] = []

    @property
    def t(self) -> float:
        """[s] the time of the next sample."""
        return sample_time(self.k, self.period, self.rate)

    def set_goal(self, i: int, goal: Sequence[float]) -> bool:
        """Give truck i the goal (x, y, theta) in `map`; whether its brain accepted it."""
        self.goals[i] = goal
        self._update_errors()
        return self.brains[i].set_goal(goal)

    def feed(self, offset: float = 0.0) -> list[tuple[int, int, DriveState]]:
        """Every active truck's feedback frame at the next sample's time + `offset` [s]."""
        return self._feed(self.t + offset)

    def retire(self, done: np.ndarray) -> None:
        """The active trucks where `done` is True leave the loop: their figures are final."""
        self.truck.select(~done)
        self.active = self.active[~done]

    def sample(self) -> LoopSample:
        """One outer period: the fixes, the brains' commands, then the PLC cycles."""
        k, period, rate, active = self.k, self.period, self.rate, self.active
        t = sample_time(k, period, rate)
        stamp_ns = self.t0_ns + round(t * 1e9)
        now = (stamp_ns + self.delay_ns) * 1e-9
        truck = self.truck
        measured = truck.measure()
        if self.disturb is not None:
            offsets = self.disturb(t, active, truck, [self.brains[i].controller for i in active])
            measured = tuple(np.asarray(m) + d for m, d in zip(measured, offsets, strict=True))
        # Python floats: the controllers' scalar math is several times slower on numpy's.
        fixes = _as_lists(measured)
        odometry = _as_lists(truck.read_odometry())
        v_d, delta_d = self.command
        inner = sample_steps(k, period, rate)
        held = inner / rate                  # this sample's command holds that long
        for j, i in enumerate(active.tolist()):
            brain = self.brains[i]
            v_d[i], delta_d[i] = brain.on_fix((fixes[0][j], fixes[1][j], fixes[2][j]),
                                              (odometry[0][j], odometry[1][j], odometry[2][j]),
                                              stamp_ns, now, self._dt)
            mode = brain.mode
            if mode is Mode.REACHED and math.isnan(self.reached_at[i]):
                self.reached_at[i] = round(t, 9)
            elif mode is Mode.ENTERING:
                self.entering[i] = True
            times = self.mode_times[i]
            times[mode.value] = times.get(mode.value, 0.0) + held
        self._dt = held
        sample = LoopSample(k, t, stamp_ns, active, fixes, truck.pose,
                            (truck.actuators.v, truck.actuators.delta),
                            (v_d[active], delta_d[active]))
        self._count_switches(sample.command)
        batch = truck.n is not None
        v_cmd, delta_cmd = sample.command if batch else (float(v_d[0]), float(delta_d[0]))
        hypot = np.hypot if batch else math.hypot
        travelled: Any = 0.0
        for j in range(1, inner + 1):
            x0, y0 = truck.body.x, truck.body.y
            truck.step(v_cmd, delta_cmd)
            travelled = travelled + hypot(truck.body.x - x0, truck.body.y - y0)
            if j % self._feedback_every == 0:
                sample.feedback += self._feed(t + j / rate)
        self.path_length[active] += travelled
        self.k += 1
        self._update_errors()
        xy_error, yaw_error = self.xy_error[active], self.yaw_error[active]
        inside = (xy_error <= self.tolerance[0]) & (yaw_error <= self.tolerance[1])
        entered = self.entered_at[active]
        now_s = round(self.t, 9)
        self.entered_at[active] = np.where(inside, np.where(np.isnan(entered), now_s, entered),
                                           np.nan)
        return sample

    def _feed(self, t: float) -> list[tuple[int, int, DriveState]]:
        stamp_ns = self.t0_ns + round(t * 1e9)
        now = stamp_ns * 1e-9
        batch = self.truck.n is not None
        fed = []
        for j, i in enumerate(self.active.tolist()):
            brain = self.brains[i]
            if isinstance(brain, SupervisorBrain) or self.record_feedback:
                state = self.truck.actuators.drive_state(j if batch else None)
                brain.on_feedback(state, stamp_ns, now)
                if self.record_feedback:
                    fed.append((stamp_ns, i, state))
        return fed

    def _count_switches(self, command: tuple[FloatArray, FloatArray]) -> None:
        active = self.active
        forward = command[0] * np.cos(command[1])
        sign = np.where(np.abs(forward) < SWITCH_DEADBAND, 0.0, np.sign(forward))
        last = self._last_sign[active]
        self.direction_switches[active] += (sign != 0) & (last != 0) & (sign != last)
        self._last_sign[active] = np.where(sign != 0, sign, last)

    def _update_errors(self) -> None:
        x, y, theta = self.truck.pose
        goals = self.goals[self.active]
        yaw_error = np.abs((goals[:, 2] - theta + math.pi) % (2 * math.pi) - math.pi)
        self.xy_error[self.active] = np.hypot(x - goals[:, 0], y - goals[:, 1])
        self.yaw_error[self.active] = yaw_error
        entering = self.entering[self.active]
        if entering.any():
            self._track_entry(entering, x, y, yaw_error)

    def _track_entry(self, entering: np.ndarray, x: Any, y: Any, yaw_error: Any) -> None:
        """The entry's figures of the active trucks where `entering`, in the goal's frame."""
        at = self.active[entering]
        goals = self.goals[at]
        dx = np.atleast_1d(x)[entering] - goals[:, 0]
        dy = np.atleast_1d(y)[entering] - goals[:, 1]
        c, s = np.cos(goals[:, 2]), np.sin(goals[:, 2])
        lateral = np.abs(c * dy - s * dx)
        self.entry_lateral[at] = np.fmax(self.entry_lateral[at], lateral)
        self.entry_heading[at] = np.fmax(self.entry_heading[at],
                                         np.atleast_1d(yaw_error)[entering])
        self.entry_trace.append((at, -(c * dx + s * dy), c * dy - s * dx))


def _as_lists(pose: tuple[Any, Any, Any]) -> tuple[list[float], list[float], list[float]]:
    x, y, theta = (np.atleast_1d(np.asarray(a, dtype=float)).tolist() for a in pose)
    return x, y, theta
