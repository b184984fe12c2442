"""The outer loop: from a measured pose and a goal pose to (v_d, delta_d), once per sample T.

`ConfigurationController` runs one phase at a time (`core.phase`; the table of transitions is
there):

| phase (module) | mode(s) | what it does |
|---|---|---|
| `Starting` (law_phases) | starting | chooses the travel direction, (37)-(38) |
| `LawDrive` (law_phases) | forward, backward | the laws; a `ProgressChecker` watches it |
| `Escaping` (law_phases) | escaping | Remark 2: off the alpha = +-pi/2 stall |
| `Holding` (dock_phases) | holding | stands, fuses fixes until a `GoalChecker` decides |
| `Aligning` (dock_phases) | aligning | turns in place to face the goal point or heading |
| `Approaching` (dock_phases) | approaching | drives straight onto the goal point |
| `Repositioning` (dock_phases) | repositioning | a leg along its axis: both turns short |
| `Entering` (dock_phases) | entering | pallet entry: from the staging pose straight in |
| `TurningInPlace` (dock_phases) | turning in place | to the goal heading (Remarks 1, 4) |
| `Settling` (dock_phases) | settling | stands `settle_time`: reached, or a move |

Idle (no goal) and reached (zero until the next goal) take no samples: the command ramps to
zero. A fault stop is the supervisor's (`core.supervisor`): it brakes with `brake` while the
phase stands, and `restart`s the drive when the fault is over. A truck pushed far from the goal
before it is reached drives with the laws again (Remark 4). The laws steer by the fix blended
with the wheel odometry (`core.pose_filter`); the final approach carries its estimate by the
odometry. `final_radius = 0` leaves the laws alone all the way, as the paper simulates them:
on the raw fixes, without the final approach, the speed cap near the goal or
`keep_wheel_side`. Plain Python, no ROS: the `configuration_controller` node feeds it poses
and goals through `core.supervisor`.
"""
from __future__ import annotations

from typing import NamedTuple

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.dock_phases import (
    Aligning,
    Approaching,
    Entering,
    Holding,
    Repositioning,
    Settling,
    TurningInPlace,
)
from forklift_nav.core.geometry import Pose2D, relative
from forklift_nav.core.law_phases import Escaping, LawDrive, Starting
from forklift_nav.core.limits import limit_command, stop_command
from forklift_nav.core.modes import DRIVING, INACTIVE, Mode
from forklift_nav.core.navigation import navigation_variables, NavigationVariables
from forklift_nav.core.odometry import roll
from forklift_nav.core.phase import Phase, PhaseContext, PoseSample, TRANSITIONS
from forklift_nav.core.pose_filter import PoseFilter

__all__ = ['ConfigurationController', 'ControllerStatus', 'Mode', 'TransitionError']

ORIGIN = Pose2D(0.0, 0.0, 0.0)


class TransitionError(RuntimeError):
    """A phase asked for a transition that `core.phase.TRANSITIONS` does not have."""


class _Inactive(Phase):
    """Idle or reached: no samples, the command ramps to zero."""

    def __init__(self, mode: Mode) -> None:
        self.mode = mode


class ControllerStatus(NamedTuple):
    """One step's outcome: the command and what it was computed from (a tuple: one a step)."""

    mode: Mode
    command: DriveCommand
    nav: NavigationVariables | None
    direction: int

    @property
    def reached(self) -> bool:
        """True once the goal is reached (and the command is zero)."""
        return self.mode is Mode.REACHED


class ConfigurationController:
    """Call `set_goal` when a goal arrives and `step` with every measured pose (period T)."""

    def __init__(self, config: ControllerConfig) -> None:
        self.ctx = PhaseContext(config)
        drive = LawDrive()
        self._phases: dict[Mode, Phase] = {
            Mode.STARTING: Starting(), Mode.FORWARD: drive, Mode.BACKWARD: drive,
            Mode.ESCAPING: Escaping(), Mode.HOLDING: Holding(), Mode.ALIGNING: Aligning(),
            Mode.APPROACHING: Approaching(), Mode.REPOSITIONING: Repositioning(),
            Mode.ENTERING: Entering(),
            Mode.TURNING: TurningInPlace(),
            Mode.SETTLING: Settling(),
            **{m: _Inactive(m) for m in INACTIVE}}
        self.phase = self._phases[Mode.IDLE]
        self.mode = Mode.IDLE             # the phase's, as the status shows it
        self.transitions: set[tuple[Mode, Mode]] = set()    # every one taken, for the tests
        self._odometry: Pose2D | None = None
        self._pose_filter = PoseFilter()

    @property
    def config(self) -> ControllerConfig:
        """The gains, limits and tolerances."""
        return self.ctx.config

    @property
    def goal(self) -> Pose2D | None:
        """The goal driven to (None: none)."""
        return self.ctx.goal

    @property
    def command(self) -> DriveCommand:
        """The last command."""
        return self.ctx.command

    @property
    def direction(self) -> int:
        """The travel direction of the laws, FORWARD (1) or BACKWARD (-1)."""
        return self.ctx.direction

    @property
    def direction_flips(self) -> int:
        """How often the laws' drive has turned its travel direction round."""
        return self.ctx.direction_flips

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take new gains, limits or tolerances; the goal and the mode are kept."""
        self.ctx.reconfigure(config)

    def set_goal(self, goal: Pose2D) -> None:
        """A new goal replaces the old one; the direction is chosen at the next pose."""
        self.ctx.goal = goal
        self.ctx.new_drive()
        self._switch(Mode.STARTING, None)

    def cancel(self) -> None:
        """Forget the goal and stop."""
        self.ctx.goal = None
        self._switch(Mode.IDLE, None)

    def brake(self, dt: float | None = None, measured_v: float | None = None) -> DriveCommand:
        """One command of a controlled stop: decelerate at `limits.fault_deceleration`.

        Over `dt` (None: T). The supervisor calls it for every command while a fault lasts
        (it alone decides when the truck is stopped) and `restart` when the cause is gone;
        the phase stands meanwhile. `measured_v`, the drive's fresh measured speed, where it
        is known: the stop never asks for more (`limits.stop_command`).
        """
        self.ctx.command = stop_command(self.command, self.config.limits, self._interval(dt),
                                        measured_v)
        return self.command

    def seed(self, measured: DriveCommand) -> None:
        """Start the next command's rate limits from the truck's measured speed and steering.

        Called when the controller takes over a standing or stopping truck (a new goal, the
        end of a fault): the last command says nothing of where a restarted bridge, a tripped
        PLC or a hand on the steering left the wheel.
        """
        self.ctx.command = measured

    def restart(self) -> None:
        """Go on to the goal after a stop, choosing the direction anew.

        A goal that was reached stays reached: the truck holds zero until the next goal,
        whatever faults came and went (a pose noisier after the fault must not start it).
        A pallet entry starts again from its staging pose: the truck backs out first.
        """
        if self.mode not in INACTIVE:
            self.ctx.restage()
            self._switch(Mode.STARTING, None)

    def step(self, pose: Pose2D, dt: float | None = None,
             odometry: Pose2D | None = None) -> ControllerStatus:
        """One sample: the command to hold until the next pose.

        `dt` [s] is the time since the previous sample (None: the period T). The limits act
        over it, but never over more than T: poses that come faster than T cannot speed up
        the ramps, and a gap cannot allow a larger step than one period would. `odometry` is
        the wheel odometry's pose of O_b (`core.odometry`, any fixed frame) at the pose's
        stamp: the final approach carries its estimate by it. Without it, the commands are
        dead-reckoned instead, which the drive's lag makes centimetres worse.
        """
        ctx, interval = self.ctx, self._interval(dt)
        motion = self._motion(odometry, dt)
        if ctx.goal is None or self.mode in INACTIVE:
            ctx.command = stop_command(ctx.command, self.config.limits, interval)
            nav = None if ctx.goal is None else navigation_variables(pose, ctx.goal)
            return ControllerStatus(self.mode, ctx.command, nav, ctx.direction)
        nav = navigation_variables(self._steering_pose(pose, motion), ctx.docking_goal)
        sample = PoseSample(pose, nav, motion)
        while True:
            wanted, following = self.phase.step(ctx, sample)
            self._switch(following, sample)
            if wanted is not None:
                break
        if self.mode is Mode.REACHED:
            ctx.command = DriveCommand(0.0, ctx.command.delta)
        else:
            ctx.command = limit_command(wanted, ctx.command, self.config.limits, interval)
        return ControllerStatus(self.mode, ctx.command, nav, ctx.direction)

    def _switch(self, mode: Mode, sample: PoseSample | None) -> None:
        """To `mode`, entering its phase if it is another one.

        A drive's direction flip (forward <-> backward) stays in its phase.
        """
        before = self.mode
        if mode is before:
            return
        if mode not in TRANSITIONS[before]:
            raise TransitionError(f'{before.value} -> {mode.value} is not a transition')
        self.transitions.add((before, mode))
        phase = self._phases[mode]
        if phase is not self.phase:
            phase.enter(self.ctx, sample, before)
            self.phase = phase
        self.mode = mode

    def _motion(self, odometry: Pose2D | None, dt: float | None) -> Pose2D:
        """How O_b moved since the last sample, in its own frame at that sample."""
        if odometry is None:
            # Dead reckoning of the command held over the last interval.
            h = self.config.gains.period if dt is None else max(dt, 0.0)
            pose, _ = roll(ORIGIN, self.command.v * h, self.command.delta,
                           self.config.wheelbase)
            self._odometry = None
            return pose
        last, self._odometry = self._odometry, odometry
        return ORIGIN if last is None else relative(last, odometry)

    def _steering_pose(self, fix: Pose2D, motion: Pose2D) -> Pose2D:
        """What the laws steer by: while they drive, the fix blended with the odometry.

        The blend (`core.pose_filter`) starts anew at the fix whenever the laws take over.
        """
        if self.mode not in DRIVING or self.config.laws_only:
            self._pose_filter.reset()
            return fix
        return self._pose_filter.update(fix, motion)

    def _interval(self, dt: float | None) -> float:
        """The time the limits act over: dt within [0, T], T when unknown."""
        period = self.config.gains.period
        return period if dt is None or dt > period else dt if dt > 0.0 else 0.0
