"""What stands between the messages and the controller: checks, faults and the safe stop.

`Supervisor` takes goals and poses as the `configuration_controller` node receives them (plain
values and a time in seconds) and returns the command to send. It refuses a goal in another
frame, with NaN or inf, with a quaternion that is not a unit rotation about z, or outside the
workspace, and leaves the truck as it was; an empty frame id cancels (a CLI can send that). It
stops the truck on a stale pose (none for `pose_timeout`), on a pose that jumps further than the
truck can move, and resumes once poses are fresh and consistent again. Offline replay
(`forklift_nav.bags.replay`) feeds recorded messages through the same class, so what it computes is
what the node computed.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.controller import ConfigurationController, ControllerConfig, Mode
from forklift_nav.core.geometry import is_planar_unit_quaternion, Pose2D, quaternion_to_yaw

RECOVERY_POSES = 5   # consistent poses needed after a jump before the truck may move again


@dataclass(frozen=True)
class SupervisorConfig:
    """The checks' parameters (names as the node's parameters)."""

    frame_id: str
    pose_timeout: float
    jump_margin: float
    workspace: tuple[float, float, float, float]   # x_min, x_max, y_min, y_max [m]

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> SupervisorConfig:
        """From flat parameters, as `core.parameters.CONTROLLER` gives them."""
        bounds = tuple(float(params[f'workspace.{k}']) for k in
                       ('x_min', 'x_max', 'y_min', 'y_max'))
        config = cls(frame_id=str(params['frame_id']),
                     pose_timeout=float(params['pose_timeout']),
                     jump_margin=float(params['jump_margin']), workspace=bounds)
        if not (config.pose_timeout > 0.0 and config.jump_margin > 0.0):
            raise ValueError('pose_timeout and jump_margin must be > 0')
        if not (bounds[0] < bounds[1] and bounds[2] < bounds[3]):
            raise ValueError(f'workspace bounds are empty: {bounds}')
        return config


@dataclass(frozen=True)
class Report:
    """What the status topic shows, in plain values."""

    mode: str
    fault: str
    goal: Pose2D | None
    command: DriveCommand
    rho: float
    alpha: float
    phi: float
    distance_error: float
    heading_error: float


class Supervisor:
    """Feed it with `on_goal`, `on_pose` and `on_tick`; publish what they return."""

    def __init__(self, controller: ConfigurationController, config: SupervisorConfig) -> None:
        self.controller = controller
        self.config = config
        self.fault = ''
        self.last_refusal = ''
        self._last_pose: Pose2D | None = None
        self._last_pose_time: float | None = None
        self._last_stamp_ns: int | None = None
        self._consistent = 0
        self._nav = (math.nan, math.nan, math.nan, math.nan)
        self.goals_accepted = 0
        self.goals_refused = 0
        self.poses_refused = 0

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> Supervisor:
        """The supervisor and controller the node builds from its parameters."""
        return cls(ConfigurationController(ControllerConfig.from_params(params)),
                   SupervisorConfig.from_params(params))

    # --- goals -------------------------------------------------------------------------

    def on_goal(self, frame_id: str, position: Sequence[float],
                orientation: Sequence[float]) -> tuple[bool, str]:
        """A goal message; returns (accepted, why). An empty frame id cancels."""
        if frame_id == '':
            self.cancel()
            return True, 'cancelled (empty frame_id)'
        reason = self._goal_problem(frame_id, position, orientation)
        if reason:
            self.goals_refused += 1
            self.last_refusal = reason
            return False, reason
        goal = Pose2D(float(position[0]), float(position[1]), quaternion_to_yaw(*orientation))
        self.controller.set_goal(goal)
        if self.fault:
            self.controller.fault()       # a new goal does not clear a fault
        self.goals_accepted += 1
        return True, f'goal ({goal.x:.3f}, {goal.y:.3f}, {goal.theta:.3f}) accepted'

    def _goal_problem(self, frame_id: str, position: Sequence[float],
                      orientation: Sequence[float]) -> str:
        if frame_id != self.config.frame_id:
            return (f"goal refused: frame '{frame_id}' is not '{self.config.frame_id}' "
                    '(no tf here to transform it)')
        values = [*position, *orientation]
        if not all(math.isfinite(v) for v in values):
            return f'goal refused: not a finite number in {values}'
        if not is_planar_unit_quaternion(*orientation):
            return f'goal refused: orientation {list(orientation)} is not a unit rotation about z'
        x_min, x_max, y_min, y_max = self.config.workspace
        if not (x_min <= position[0] <= x_max and y_min <= position[1] <= y_max):
            return (f'goal refused: ({position[0]:.3f}, {position[1]:.3f}) is outside the '
                    f'workspace x [{x_min}, {x_max}], y [{y_min}, {y_max}]')
        return ''

    def cancel(self) -> None:
        """Forget the goal and stop."""
        self.controller.cancel()

    # --- poses and time ----------------------------------------------------------------

    def on_pose(self, frame_id: str, x: float, y: float, orientation: Sequence[float],
                now: float, stamp_ns: int | None = None) -> DriveCommand | None:
        """A pose message at time `now` [s]; returns the command, or None for a refused pose.

        `stamp_ns` is the pose's own stamp [ns]: the limits act over the time between two
        stamps, i.e. between two measurements, as the offline replay sees it too (integer
        nanoseconds, so that both compute the same). Without stamps, arrival times count.
        """
        if frame_id != self.config.frame_id or not all(
                math.isfinite(v) for v in (x, y, *orientation)) or not (
                is_planar_unit_quaternion(*orientation)):
            self.poses_refused += 1
            return None
        pose = Pose2D(x, y, quaternion_to_yaw(*orientation))
        jumped = self._jumped(pose, now)
        dt = self._interval(now, stamp_ns)
        self._last_pose, self._last_pose_time, self._last_stamp_ns = pose, now, stamp_ns
        if jumped:
            self._consistent = 0
            return self._stop('pose jump: the pose moved further than the truck can')
        self._consistent += 1
        if self.fault and (not self.fault.startswith('pose jump')
                           or self._consistent >= RECOVERY_POSES):
            self.fault = ''
            self.controller.resume()
        if self.fault:
            return self._stop(self.fault)
        status = self.controller.step(pose, dt)
        if status.nav is not None:
            self._nav = tuple(status.nav)
        return status.command

    def _interval(self, now: float, stamp_ns: int | None) -> float | None:
        """Seconds since the previous pose: by stamps where both have one, else by arrival."""
        if stamp_ns is not None and self._last_stamp_ns is not None:
            return (stamp_ns - self._last_stamp_ns) * 1e-9
        if self._last_pose_time is None:
            return None
        return now - self._last_pose_time

    def _jumped(self, pose: Pose2D, now: float) -> bool:
        if self._last_pose is None or self._last_pose_time is None:
            return False
        dt = max(now - self._last_pose_time, 0.0)
        reach = (self.controller.config.limits.v_max * dt * 1.5 + self.config.jump_margin)
        return math.hypot(pose.x - self._last_pose.x, pose.y - self._last_pose.y) > reach

    def on_tick(self, now: float) -> DriveCommand | None:
        """Called periodically: a stop command while poses are stale, else None."""
        stale = (self._last_pose_time is None
                 or now - self._last_pose_time > self.config.pose_timeout)
        if not stale:
            return None
        if self._last_pose_time is None and self.controller.goal is None:
            return None                   # nothing heard yet and nothing to do: no fault
        return self._stop(f'stale pose: none for more than {self.config.pose_timeout:g} s')

    def _stop(self, fault: str) -> DriveCommand:
        self.fault = fault
        return self.controller.fault()

    # --- status ------------------------------------------------------------------------

    def report(self) -> Report:
        """The controller's state for the status topic."""
        c = self.controller
        mode = Mode.STOPPED.value if self.fault else c.mode.value
        rho, alpha, phi, heading = self._nav
        return Report(mode=mode, fault=self.fault, goal=c.goal, command=c.command, rho=rho,
                      alpha=alpha, phi=phi, distance_error=rho, heading_error=heading)
