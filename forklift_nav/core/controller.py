"""The outer loop: from a measured pose and a goal pose to (v_d, delta_d), once per sample T.

`ConfigurationController` is the state machine around the laws of `control_laws`:

- a goal arrives: the travel direction is chosen from the goal's side, (37)-(38), and kept; it
  flips only when |alpha| of the travel direction has been past pi/2 by `direction_hysteresis`
  for `direction_confirm` samples, so pose noise near |alpha| = pi/2 cannot make it chatter;
- driving: the nominal or robust law; a truck stalled at the alpha = +-pi/2 equilibrium is
  pushed off it at `escape_speed` for `escape_time` (Remark 2); a drive that has not brought
  rho below 90 % of its best for `progress_timeout` falls back to the final approach's moves,
  whatever the distance, so that no start can keep the truck circling;
- final approach, within `final_radius` of the goal position. There the bearing to the goal,
  hence alpha and phi, carries the position noise divided by rho (0.014 m / 0.1 m = 0.14 rad)
  and the laws, whose steering gain on alpha' is k_v2 l, turn it into steering noise. So the
  truck stands still, averages `hold_samples` poses, and moves in steps it can measure:
  turn in place to face the goal point if it is off to the side, drive straight to it by
  dead reckoning, stand and average again, and once on the goal position turn in place to the
  goal heading (the rho = 0 case of Remarks 1 and 4). Turning in place does not move O_b.
- reached: the pose, averaged over `settle_time`, is within both tolerances; the command is
  zero and stays zero until the next goal, so the truck does not wander at the goal. A truck
  pushed far from the goal before that drives with the laws again (Remark 4).

`final_radius = 0` leaves the laws alone all the way, as the paper simulates them.
Plain Python, no ROS: the `configuration_controller` node feeds it poses and goals.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import enum
import math
from typing import Any

from forklift_nav.core.control_laws import configuration_law, DriveCommand, Gains, turn_in_place
from forklift_nav.core.geometry import Pose2D, wrap_angle
from forklift_nav.core.limits import limit_command, Limits, stop_command
from forklift_nav.core.navigation import (
    FORWARD,
    goal_region,
    navigation_variables,
    NavigationVariables,
    virtual_angles,
)

# The final approach aims at half the position tolerance and accepts a straight approach when
# the goal point is within a quarter of it of the truck's axis.
AIM = 0.5
ON_AXIS = 0.25


class Mode(enum.Enum):
    """What the controller is doing; the values are what the status topic shows."""

    IDLE = 'idle'
    STARTING = 'starting'       # a goal arrived; the direction is chosen at the next pose
    FORWARD = 'forward'
    BACKWARD = 'backward'
    ESCAPING = 'escaping'
    HOLDING = 'holding'
    ALIGNING = 'aligning'
    APPROACHING = 'approaching'
    TURNING = 'turning in place'
    SETTLING = 'settling'
    REACHED = 'reached'
    STOPPED = 'stopped by fault'


DRIVING = (Mode.FORWARD, Mode.BACKWARD)
INACTIVE = (Mode.IDLE, Mode.REACHED, Mode.STOPPED)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller needs besides poses and goals."""

    gains: Gains
    limits: Limits
    wheelbase: float
    robust: bool
    xy_tolerance: float
    yaw_tolerance: float
    settle_time: float
    final_radius: float
    hold_samples: int
    approach_speed: float
    direction_hysteresis: float
    direction_confirm: int
    escape_speed: float
    escape_time: float
    progress_timeout: float

    def __post_init__(self) -> None:
        for name in ('wheelbase', 'xy_tolerance', 'yaw_tolerance', 'approach_speed',
                     'escape_speed', 'escape_time', 'progress_timeout'):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f'{name} must be a positive finite number, got {value}')
        if not (0.0 <= self.final_radius < math.inf and 0.0 <= self.settle_time < math.inf):
            raise ValueError('final_radius and settle_time must be finite and >= 0')
        if 0.0 < self.final_radius <= self.xy_tolerance:
            raise ValueError(f'final_radius {self.final_radius} must be 0 (laws only) or '
                             f'larger than xy_tolerance {self.xy_tolerance}')
        if not 0.0 <= self.direction_hysteresis < 0.5 * math.pi:
            raise ValueError('direction_hysteresis must be in [0, pi/2)')
        if self.direction_confirm < 1 or self.hold_samples < 1:
            raise ValueError('direction_confirm and hold_samples must be >= 1')

    @classmethod
    def from_params(cls, params: Mapping[str, Any], **overrides: Any) -> ControllerConfig:
        """Build from flat parameters, as `core.parameters.CONTROLLER` gives them.

        `overrides` with the value None are ignored (unset command-line options).
        """
        p = {**params, **{k: v for k, v in overrides.items() if v is not None}}
        gains = Gains(**{name: float(p[name]) for name in
                         ('k_v1', 'k_v2', 'k_v3', 'epsilon', 'k_bar', 'period', 'k_theta',
                          'phi_max')})
        limits = Limits(**{name: float(p[f'limits.{name}']) for name in
                           ('v_max', 'a_max', 'delta_max', 'delta_rate_max',
                            'steering_error_max', 'turn_rate_max', 'fault_deceleration')})
        if p['law'] not in ('robust', 'nominal'):
            raise ValueError(f"law must be 'robust' or 'nominal', not {p['law']!r}")
        floats = ('xy_tolerance', 'yaw_tolerance', 'settle_time', 'final_radius',
                  'approach_speed', 'direction_hysteresis', 'escape_speed', 'escape_time',
                  'progress_timeout')
        return cls(gains=gains, limits=limits, wheelbase=float(p['truck.wheelbase']),
                   robust=p['law'] == 'robust',
                   hold_samples=int(p['hold_samples']),
                   direction_confirm=int(p['direction_confirm']),
                   **{name: float(p[name]) for name in floats})


@dataclass(frozen=True)
class ControllerStatus:
    """One step's outcome: the command and what it was computed from."""

    mode: Mode
    command: DriveCommand
    nav: NavigationVariables | None
    direction: int

    @property
    def reached(self) -> bool:
        """True once the goal is reached (and the command is zero)."""
        return self.mode is Mode.REACHED


def mean_pose(poses: Sequence[Pose2D]) -> Pose2D:
    """Average of poses (headings averaged on the circle)."""
    n = len(poses)
    return Pose2D(sum(p.x for p in poses) / n, sum(p.y for p in poses) / n,
                  math.atan2(sum(math.sin(p.theta) for p in poses),
                             sum(math.cos(p.theta) for p in poses)))


class ConfigurationController:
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
        self._target = 0.0      # heading to turn to, or distance to drive, in the final approach
        self._travelled = 0.0
        self._align_tolerance = 0.0
        self._held: list[Pose2D] = []
        self._reached_before_fault = False

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take new gains, limits or tolerances; the goal and the mode are kept."""
        self.config = config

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

    def fault(self, dt: float | None = None) -> DriveCommand:
        """A fault stop: decelerate at `limits.fault_deceleration` over `dt` (None: T).

        Called for every command while the fault lasts; `resume` when the cause is gone.
        """
        if self.mode is not Mode.STOPPED:
            self._reached_before_fault = self.mode is Mode.REACHED
        self.mode = Mode.STOPPED
        self.command = stop_command(self.command, self.config.limits, self._interval(dt))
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

    def step(self, pose: Pose2D, dt: float | None = None) -> ControllerStatus:
        """One sample: the command to hold until the next pose.

        `dt` [s] is the time since the previous sample (None: the period T). The limits act
        over it, but never over more than T: poses that come faster than T cannot speed up
        the ramps, and a gap cannot allow a larger step than one period would.
        """
        period = self.config.gains.period
        interval = self._interval(dt)
        if self.goal is None or self.mode in INACTIVE:
            self.command = stop_command(self.command, self.config.limits, interval)
            nav = None if self.goal is None else navigation_variables(pose, self.goal)
            return ControllerStatus(self.mode, self.command, nav, self.direction)
        nav = navigation_variables(pose, self.goal)
        if self._direction_pending:
            self._start(nav)
        wanted = self._wanted(pose, nav)
        if self.mode is Mode.REACHED:
            self.command = DriveCommand(0.0, self.command.delta)
        else:
            self.command = limit_command(wanted, self.command, self.config.limits, interval)
        if self.mode is Mode.APPROACHING:
            # Dead reckoning over the coming interval, taken as long as the last one.
            self._travelled += (self.command.v * math.cos(self.command.delta)
                                * (period if dt is None else max(dt, 0.0)))
        return ControllerStatus(self.mode, self.command, nav, self.direction)

    def _interval(self, dt: float | None) -> float:
        """The time the limits act over: dt within [0, T], T when unknown."""
        period = self.config.gains.period
        return period if dt is None else min(max(dt, 0.0), period)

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

    def _wanted(self, pose: Pose2D, nav: NavigationVariables) -> DriveCommand:
        cfg = self.config
        if self.mode in DRIVING:
            self._watch_progress(nav.rho)
            if nav.rho < cfg.final_radius or self._forced:
                self._hold()
        if self.mode not in DRIVING and self.mode is not Mode.ESCAPING:
            return self._final_approach(pose)
        if self.mode is Mode.ESCAPING:
            self._countdown -= 1
            if self._countdown <= 0:
                self._start(nav)
            return DriveCommand(self.direction * cfg.escape_speed, self.command.delta)
        self._keep_or_flip_direction(nav)
        wanted = configuration_law(nav.rho, nav.alpha, nav.phi, self.direction, cfg.gains,
                                   cfg.wheelbase, cfg.robust)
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
        alpha_v, _ = virtual_angles(nav.alpha, nav.phi, self.direction)
        stalled = (abs(wanted.v) < 0.5 * cfg.escape_speed and abs(math.cos(alpha_v)) < 0.1
                   and nav.rho > cfg.xy_tolerance)
        self._stalled = self._stalled + 1 if stalled else 0
        if self._stalled < 3:
            return wanted
        self._stalled = 0
        self.mode = Mode.ESCAPING
        self._countdown = max(1, round(cfg.escape_time / cfg.gains.period))
        return DriveCommand(self.direction * cfg.escape_speed, self.command.delta)

    # --- final approach ------------------------------------------------------------------

    def _hold(self) -> None:
        self.mode = Mode.HOLDING
        self._held = []

    def _final_approach(self, pose: Pose2D) -> DriveCommand:
        """One step of holding, aligning, approaching, turning or settling."""
        if self.mode in (Mode.HOLDING, Mode.SETTLING):
            self._stand(pose)
        if self.mode in (Mode.ALIGNING, Mode.TURNING):
            return self._turn(pose)
        if self.mode is Mode.APPROACHING:
            return self._approach()
        return DriveCommand(0.0, self.command.delta)

    def _stand(self, pose: Pose2D) -> None:
        cfg = self.config
        if self.command.v == 0.0:           # stood still through the last period
            self._held.append(pose)
        if (self.mode is Mode.SETTLING
                and abs(wrap_angle(self.goal.theta - pose.theta)) > cfg.yaw_tolerance):
            self._turn_to(self.goal.theta, Mode.TURNING)
            return
        needed = (cfg.hold_samples if self.mode is Mode.HOLDING
                  else max(1, round(cfg.settle_time / cfg.gains.period)))
        if len(self._held) >= needed:
            self._decide(mean_pose(self._held))

    def _turn(self, pose: Pose2D) -> DriveCommand:
        """Turn in place to `_target` (a heading), measuring the heading every sample."""
        cfg = self.config
        error = wrap_angle(self._target - pose.theta)
        done = 0.25 * cfg.yaw_tolerance if self.mode is Mode.TURNING else self._align_tolerance
        if abs(error) <= done:
            if self.mode is Mode.TURNING:
                self.mode, self._held = Mode.SETTLING, []
            else:
                self._hold()
            return DriveCommand(0.0, self.command.delta)
        k_theta = min(cfg.gains.k_theta, cfg.limits.turn_rate_max / abs(error))
        wanted = turn_in_place(error, k_theta, cfg.wheelbase, self.command.delta)
        if abs(wanted.delta - self.command.delta) > 0.01:
            return DriveCommand(0.0, wanted.delta)    # the wheel first turns across, standing
        return wanted

    def _approach(self) -> DriveCommand:
        """Drive `_target` metres (signed) straight ahead, by dead reckoning of the commands."""
        cfg = self.config
        remaining = self._target - self._travelled
        if abs(remaining) < 1e-4 or remaining * self._target < 0.0:
            self._hold()
            return DriveCommand(0.0, self.command.delta)
        speed = min(cfg.approach_speed, math.sqrt(2.0 * cfg.limits.a_max * abs(remaining)),
                    abs(remaining) / cfg.gains.period)
        return DriveCommand(math.copysign(speed, remaining), 0.0)

    def _decide(self, held: Pose2D) -> None:
        """From an averaged standing pose: reached, turn, approach, align or drive again."""
        cfg = self.config
        nav = navigation_variables(held, self.goal)
        if not self._forced and nav.rho > 1.5 * max(cfg.final_radius,
                                                      cfg.xy_tolerance):     # Remark 4
            self._direction_pending = True
            self.mode = Mode.STARTING
            return
        heading_error = abs(wrap_angle(self.goal.theta - held.theta))
        if (self.mode is Mode.SETTLING and nav.rho <= cfg.xy_tolerance
                and heading_error <= cfg.yaw_tolerance):
            self.mode = Mode.REACHED
            return
        if nav.rho <= AIM * cfg.xy_tolerance or (
                self.mode is Mode.SETTLING and nav.rho <= cfg.xy_tolerance):
            self._turn_to(self.goal.theta, Mode.TURNING)
            return
        along = nav.rho * math.cos(nav.alpha)      # goal in the body frame of the held pose
        across = nav.rho * math.sin(nav.alpha)
        if abs(across) <= ON_AXIS * cfg.xy_tolerance:
            self.mode, self._target, self._travelled = Mode.APPROACHING, along, 0.0
            return
        bearing = held.theta + nav.alpha
        facing = bearing if abs(nav.alpha) <= 0.5 * math.pi else bearing + math.pi
        self._align_tolerance = 0.5 * ON_AXIS * cfg.xy_tolerance / nav.rho
        self._turn_to(wrap_angle(facing), Mode.ALIGNING)

    def _turn_to(self, heading: float, mode: Mode) -> None:
        self.mode, self._target = mode, heading
