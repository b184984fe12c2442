"""The outer loop: from a measured pose and a goal pose to (v_d, delta_d), once per sample T.

`ConfigurationController` is the state machine around the laws of `control_laws`:

- a goal arrives: the travel direction is chosen from the goal's side, (37)-(38), and kept; it
  flips only when |alpha| of the travel direction has been past pi/2 by `direction_hysteresis`
  for `direction_confirm` samples, so pose noise near |alpha| = pi/2 cannot make it chatter;
- driving: the nominal or robust law, on the fix blended with the wheel odometry
  (`core.pose_filter`), the wheel kept on its side near +-pi/2 (`keep_wheel_side`) and no
  faster than the truck stops within rho; a truck stalled at the alpha = +-pi/2 equilibrium is
  pushed off it at `escape_speed` for `escape_time` (Remark 2); a drive that has not brought
  rho below 90 % of its best for `progress_timeout` falls back to the final approach's moves,
  whatever the distance, so that no start can keep the truck circling;
- final approach, within `final_radius` of the goal position (`core.final_approach`): the
  truck stands and averages fixes (`core.pose_estimate`) until their bound decides, so their
  number follows the tolerance and the sensor's noise (a tolerance that would need more than
  `max_hold_time` of them is refused), and moves in steps the wheel odometry measures;
- reached: the estimate within both tolerances by its bound, after `settle_time` standing; the
  command is zero and stays zero until the next goal, so the truck does not wander at the
  goal. A truck pushed far from the goal before that drives with the laws again (Remark 4).

`final_radius = 0` leaves the laws alone all the way, as the paper simulates them: on the raw
fixes, without the final approach, the speed cap near the goal or `keep_wheel_side`.
Plain Python, no ROS: the `configuration_controller` node feeds it poses and goals.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from forklift_nav.core.control_laws import configuration_law, DriveCommand, keep_wheel_side
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.final_approach import FinalApproach
from forklift_nav.core.geometry import Pose2D, relative
from forklift_nav.core.limits import limit_command, stop_command
from forklift_nav.core.modes import DRIVING, INACTIVE, Mode
from forklift_nav.core.navigation import (
    FORWARD,
    goal_region,
    navigation_variables,
    NavigationVariables,
    virtual_angles,
)
from forklift_nav.core.odometry import roll
from forklift_nav.core.pose_estimate import PoseEstimate
from forklift_nav.core.pose_filter import PoseFilter

__all__ = ['ConfigurationController', 'ControllerStatus', 'Mode']

ORIGIN = Pose2D(0.0, 0.0, 0.0)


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


class ConfigurationController(FinalApproach):
    """Call `set_goal` when a goal arrives and `step` with every measured pose (period T)."""

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self.goal: Pose2D | None = None
        self.mode = Mode.IDLE
        self.direction = FORWARD
        self.command = DriveCommand(0.0, 0.0)
        self.direction_flips = 0
        self._direction_pending = False
        self._past_boundary = 0
        self._stalled = 0
        self._countdown = 0
        self._best_rho = math.inf
        self._no_progress = 0
        self._forced = False    # final approach entered by the progress watchdog
        self._target = 0.0      # heading to turn to in the final approach
        self._approach_direction = FORWARD
        self._along_goal = False    # the move turns to the goal heading and drives along it
        self._estimate = PoseEstimate(config.sigma_xy, config.sigma_theta)
        self._stand_fixes = 0   # fixes fused since O_b last moved
        self._fixes_here = 0    # fixes fused in the present stand or settle
        self._steered = 0       # periods the steering command has stood at the move's angle
        self._odometry: Pose2D | None = None
        self._pose_filter = PoseFilter()
        self._reached_before_fault = False

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take new gains, limits or tolerances; the goal and the mode are kept."""
        self.config = config
        self._estimate.sigma_xy, self._estimate.sigma_theta = config.sigma_xy, config.sigma_theta

    def set_goal(self, goal: Pose2D) -> None:
        """A new goal replaces the old one; the direction is chosen at the next pose."""
        self.goal = goal
        self._reached_before_fault = False
        self.mode = Mode.STARTING
        self._direction_pending = True
        self._forced = False

    def cancel(self) -> None:
        """Forget the goal and stop."""
        self.goal = None
        self._reached_before_fault = False
        self.mode = Mode.IDLE

    def fault(self, dt: float | None = None, measured_v: float | None = None) -> DriveCommand:
        """A fault stop: decelerate at `limits.fault_deceleration` over `dt` (None: T).

        Called for every command while the fault lasts; `resume` when the cause is gone.
        `measured_v`, the drive's fresh measured speed, where it is known: the stop never
        asks for more (`limits.stop_command`).
        """
        if self.mode is not Mode.STOPPED:
            self._reached_before_fault = self.mode is Mode.REACHED
        self.mode = Mode.STOPPED
        self.command = stop_command(self.command, self.config.limits, self._interval(dt),
                                    measured_v)
        return self.command

    def seed(self, measured: DriveCommand) -> None:
        """Start the next command's rate limits from the truck's measured speed and steering.

        Called when the controller takes over a standing or stopping truck (a new goal, the
        end of a fault): the last command says nothing of where a restarted bridge, a tripped
        PLC or a hand on the steering left the wheel.
        """
        self.command = measured

    def resume(self) -> None:
        """Leave a fault stop: go on to the goal, choosing the direction anew.

        A goal that was reached stays reached: the truck holds zero until the next goal,
        whatever faults came and went (a pose noisier after the fault must not start it).
        """
        if self.mode is not Mode.STOPPED:
            return
        if self._reached_before_fault:
            self.mode = Mode.REACHED
        else:
            self.mode = Mode.IDLE if self.goal is None else Mode.STARTING
            self._direction_pending = True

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
        interval = self._interval(dt)
        motion = self._motion(odometry, dt)
        if self.goal is None or self.mode in INACTIVE:
            self.command = stop_command(self.command, self.config.limits, interval)
            nav = None if self.goal is None else navigation_variables(pose, self.goal)
            return ControllerStatus(self.mode, self.command, nav, self.direction)
        nav = navigation_variables(self._steering_pose(pose, motion), self.goal)
        if self._direction_pending:
            self._start(nav)
        wanted = self._wanted(pose, nav, motion)
        if self.mode is Mode.REACHED:
            self.command = DriveCommand(0.0, self.command.delta)
        else:
            self.command = limit_command(wanted, self.command, self.config.limits, interval)
        return ControllerStatus(self.mode, self.command, nav, self.direction)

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

    # --- driving with the laws -----------------------------------------------------------

    def _start(self, nav: NavigationVariables) -> None:
        self._direction_pending = False
        if nav.rho < self.config.final_radius:
            self._hold()
            return
        self.direction = goal_region(nav.alpha)                                  # (37)-(38)
        self.mode = Mode.FORWARD if self.direction == FORWARD else Mode.BACKWARD
        self._past_boundary = self._stalled = self._no_progress = 0
        self._best_rho = nav.rho

    def _wanted(self, pose: Pose2D, nav: NavigationVariables, motion: Pose2D) -> DriveCommand:
        cfg = self.config
        if self.mode in DRIVING:
            self._watch_progress(nav.rho)
            if nav.rho < cfg.final_radius or self._forced:
                self._hold()
        if self.mode not in DRIVING and self.mode is not Mode.ESCAPING:
            return self._final_approach(pose, motion)
        if self.mode is Mode.ESCAPING:
            self._countdown -= 1
            if self._countdown <= 0:
                self._start(nav)
            return DriveCommand(self.direction * cfg.escape_speed, self.command.delta)
        self._keep_or_flip_direction(nav)
        wanted = configuration_law(nav.rho, nav.alpha, nav.phi, self.direction, cfg.gains,
                                   cfg.wheelbase, cfg.robust)
        if not cfg.laws_only:
            wanted = keep_wheel_side(wanted, self.command.delta)
            # No faster than the truck stops within rho: the final approach takes over inside
            # final_radius, and a truck still at speed there would brake past the goal.
            stop_within = self._braking_speed(nav.rho)
            if abs(wanted.v) > stop_within:
                wanted = DriveCommand(math.copysign(stop_within, wanted.v), wanted.delta)
        return self._escape_if_stalled(nav, wanted)

    def _watch_progress(self, rho: float) -> None:
        if rho < 0.9 * self._best_rho:
            self._best_rho, self._no_progress = rho, 0
            return
        self._no_progress += 1
        if self._no_progress * self.config.gains.period >= self.config.progress_timeout:
            self._forced = True

    def _keep_or_flip_direction(self, nav: NavigationVariables) -> None:
        alpha_v, _ = virtual_angles(nav.alpha, nav.phi, self.direction)
        if abs(alpha_v) > 0.5 * math.pi + self.config.direction_hysteresis:
            self._past_boundary += 1
        else:
            self._past_boundary = 0
        if self._past_boundary >= self.config.direction_confirm:
            self.direction = -self.direction
            self.mode = Mode.FORWARD if self.direction == FORWARD else Mode.BACKWARD
            self.direction_flips += 1
            self._past_boundary = 0

    def _escape_if_stalled(self, nav: NavigationVariables, wanted: DriveCommand) -> DriveCommand:
        """Remark 2: at alpha = +-pi/2 with phi = +-1 both virtual inputs vanish."""
        cfg = self.config
        # |cos| of alpha and of the virtual alpha - pi are the same: either direction.
        stalled = (abs(wanted.v) < 0.5 * cfg.escape_speed and abs(math.cos(nav.alpha)) < 0.1
                   and nav.rho > cfg.xy_tolerance)
        self._stalled = self._stalled + 1 if stalled else 0
        if self._stalled < 3:
            return wanted
        self._stalled = 0
        self.mode = Mode.ESCAPING
        self._countdown = max(1, round(cfg.escape_time / cfg.gains.period))
        return DriveCommand(self.direction * cfg.escape_speed, self.command.delta)
