"""What stands between the messages and the controller: checks, faults and the safe stop.

`Supervisor` takes goals, poses and the drive's feedback as the `configuration_controller` node
receives them (plain values, stamps in nanoseconds and a steady time in seconds) and returns
the command to send. It refuses a goal in another frame, with NaN or inf, with a quaternion
that is not a unit rotation about z, or outside the workspace (so is its pallet entry's staging
pose, `core.entry`), and leaves the truck as it was; an empty frame id cancels (a CLI can send
that). The truck never acts on one unchecked input:

- every fix is checked against the wheel odometry (`core.pose_check`, `core.odometry`);
- no pose for `pose_timeout`, or no `drive_feedback` for `feedback_timeout` while there is a
  goal, is a fault (`now` is a steady clock: `use_sim_time` changes the stamps, not whether
  the checks run);
- a drive that does not follow the commands (`TRACKING_BAND`) is a fault;
- the node not running for longer than a timeout (`on_stall`) is a fault of its own, not a
  stale input: what came meanwhile waits in the queues, and the silence it judges starts anew;
- every fault stops the truck under control (`limits.fault_deceleration`) and is kept until the
  fixes have agreed with the wheels for `pose_check.recovery_time`; then the commands start
  again from the measured speed and steering, not from the last command.

Offline replay (`forklift_nav.bags.replay`) feeds recorded messages through the same class, so
what it computes is what the node computed.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.controller import ConfigurationController, Mode
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.drive_joints import DriveState
from forklift_nav.core.entry import staging_pose
from forklift_nav.core.geometry import is_planar_unit_quaternion, Pose2D, quaternion_to_yaw
from forklift_nav.core.odometry import OdometrySample, WheelOdometry
from forklift_nav.core.pose_check import PoseCheck, PoseCheckConfig

# The kinds of fault, in the order the status names them.
STALE_POSE, STALE_FEEDBACK, POSE_CHECK = 'stale pose', 'stale feedback', 'pose check'
TRACKING, FOREIGN, STALL = 'drive tracking', 'foreign commander', 'controller stall'
KINDS = (STALL, STALE_POSE, STALE_FEEDBACK, POSE_CHECK, TRACKING, FOREIGN)
# The drive follows the commands within TRACKING_BAND (the PLC's PD lags a ramp by < 0.25 m/s
# in the Monte Carlo): further off for TRACKING_TIME means the PLC does not follow (a trip, an
# e-stop, a drive fault). The fault holds until the stop has brought the command to 0 and the
# truck stands (STANDING), so that the PLC sees the zero command it needs to re-arm.
TRACKING_BAND, TRACKING_TIME, STANDING = 0.4, 0.5, 0.05    # [m/s], [s], [m/s]
# [s] `on_tick` at least this often (the node's timer; also at every feedback sample): a
# timeout (0.25-0.3 s) is seen within it of running out, inside the 0.35 s the safety issue
# asks, whatever T is.
CHECK_PERIOD = 0.1
# [s] a tick later than this past CHECK_PERIOD means the node did not run (`on_stall`); less is
# the scheduler's jitter, not a stall.
STALL_JITTER = 0.05


@dataclass(frozen=True)
class SupervisorConfig:
    """The checks' parameters (names as the node's parameters)."""

    frame_id: str
    pose_timeout: float
    feedback_timeout: float
    wheel_radius: float
    workspace: tuple[float, float, float, float]   # x_min, x_max, y_min, y_max [m]
    pose_check: PoseCheckConfig

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> SupervisorConfig:
        """From flat parameters, as `core.parameters.CONTROLLER` gives them."""
        x_min, x_max, y_min, y_max = (float(params[f'workspace.{k}']) for k in
                                      ('x_min', 'x_max', 'y_min', 'y_max'))
        bounds = (x_min, x_max, y_min, y_max)
        config = cls(frame_id=str(params['frame_id']),
                     pose_timeout=float(params['pose_timeout']),
                     feedback_timeout=float(params['feedback_timeout']),
                     wheel_radius=float(params['truck.wheel_radius']), workspace=bounds,
                     pose_check=PoseCheckConfig.from_params(params))
        if not (config.pose_timeout > 0.0 and config.feedback_timeout > 0.0):
            raise ValueError('pose_timeout and feedback_timeout must be > 0')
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
        self.faults: dict[str, str] = {}        # kind -> what is wrong, while it lasts
        self.stopped = False                    # braking (or stood) for a fault since
        self.last_refusal = ''
        limits = controller.config.limits
        self.odometry = WheelOdometry(controller.config.wheelbase, limits.delta_rate_max,
                                      max(limits.a_max, limits.fault_deceleration))
        self.pose_check = PoseCheck(config.pose_check)
        self.measured: DriveState | None = None
        self._last_pose_time: float | None = None
        self._last_stamp_ns: int | None = None
        self._last_feedback_time: float | None = None
        self._awaited_since: float | None = None   # the first check that needed a stream
        self._last_command_time: float | None = None
        self._off_track_since: int | None = None
        self._nav = (math.nan, math.nan, math.nan, math.nan)
        self.goals_accepted = 0
        self.goals_refused = 0
        self.poses_refused = 0
        self.faults_seen = 0
        self.feedback_refused = 0

    @property
    def fault(self) -> str:
        """What stops the truck ('' when nothing does): every fault, in the order of KINDS."""
        return '; '.join(self.faults[k] for k in KINDS if k in self.faults)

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
            return False, self.refuse_goal(reason)
        goal = Pose2D(float(position[0]), float(position[1]), quaternion_to_yaw(*orientation))
        standing = not self.stopped and self.controller.mode in (Mode.IDLE, Mode.REACHED)
        self.controller.set_goal(goal)
        if standing and self.measured is not None:
            self.controller.seed(DriveCommand(self.measured.v, self.measured.delta))
        self.stopped = self.stopped or bool(self.faults)    # a new goal clears no fault
        self.goals_accepted += 1
        return True, f'goal ({goal.x:.3f}, {goal.y:.3f}, {goal.theta:.3f}) accepted'

    def refuse_goal(self, reason: str) -> str:
        """Count a refused goal (also one the node refuses for its sender); the reason."""
        self.goals_refused += 1
        self.last_refusal = reason
        return reason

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
        entry = self.controller.config.entry_length
        if entry > 0.0:       # the truck docks on the staging pose first (core.entry)
            staged = staging_pose(Pose2D(position[0], position[1],
                                         quaternion_to_yaw(*orientation)), entry)
            if not (x_min <= staged.x <= x_max and y_min <= staged.y <= y_max):
                return (f'goal refused: its staging pose ({staged.x:.3f}, {staged.y:.3f}), '
                        f'entry_length {entry:g} m behind it, is outside the workspace '
                        f'x [{x_min}, {x_max}], y [{y_min}, {y_max}]')
        return ''

    def cancel(self) -> None:
        """Forget the goal and stop."""
        self.controller.cancel()

    # --- poses, feedback and time -------------------------------------------------------

    def on_feedback(self, state: DriveState, stamp_ns: int,
                    now: float) -> OdometrySample | None:
        """A `drive_feedback` sample at steady time `now` [s]; returns the odometry after it.

        A sample without a finite wheel angle says nothing of how far the truck rolled: it is
        refused (None) and does not count as feedback.
        """
        if not math.isfinite(state.wheel_angle):
            self.feedback_refused += 1
            return None
        self.measured = state
        self._last_feedback_time = now
        if self.faults.pop(STALE_FEEDBACK, None) is not None:
            self.pose_check.distrust()    # the wheels are back: the fixes must agree anew
        self._check_tracking(state, stamp_ns)
        return self.odometry.update(state, self.config.wheel_radius, stamp_ns)

    def _check_tracking(self, state: DriveState, stamp_ns: int) -> None:
        """The truck's measured speed against the command it is following."""
        commanded = self.controller.command.v
        if TRACKING in self.faults:
            if commanded == 0.0 and abs(state.v) < STANDING:
                del self.faults[TRACKING]
            return
        if abs(commanded - state.v) <= TRACKING_BAND:
            self._off_track_since = None
            return
        if self._off_track_since is None:
            self._off_track_since = stamp_ns
        if (stamp_ns - self._off_track_since) * 1e-9 >= TRACKING_TIME:
            self._off_track_since = None
            self._raise(TRACKING, f'drive tracking: commanded {commanded:.2f} m/s, the drive '
                        f'does {state.v:.2f} m/s for {TRACKING_TIME:g} s (a PLC trip or stop?)')

    def on_pose(self, frame_id: str, x: float, y: float, orientation: Sequence[float],
                now: float, stamp_ns: int | None = None) -> DriveCommand | None:
        """A pose message at steady time `now` [s]; the command, or None for a refused pose.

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
        stamp = stamp_ns if stamp_ns is not None else round(now * 1e9)
        if self._stale(self._last_pose_time, now, self.config.pose_timeout):
            self.pose_check.distrust()    # a gap (a paused node gets no tick): trust anew
        self.faults.pop(STALE_POSE, None)
        dt = self._interval(now, stamp_ns)
        self._last_pose_time, self._last_stamp_ns = now, stamp_ns
        self._check_feedback(now)
        odometry = self.odometry.measured_at(stamp)
        if STALE_FEEDBACK in self.faults or (odometry is None
                                             and self.odometry.latest is not None
                                             and not self.odometry.began_after(stamp)):
            # The wheels have not said where the truck went since: nothing to check the fix
            # against, so it drives nothing (the fixes agree anew once they are back). A fix
            # measured just before the wheels' first sample, though it came after it, is
            # what it would have been had it come first: the start, nothing to compare with.
            # The stamps decide, not which of the two messages the node took first.
            self.pose_check.distrust()
            self._raise(POSE_CHECK, 'pose check: no wheel odometry at the fix')
        elif self.pose_check.check(pose, stamp, odometry):
            self.faults.pop(POSE_CHECK, None)
            self.faults.pop(STALL, None)
        else:
            self._raise(POSE_CHECK, self.pose_check.fault or 'pose check: recovering')
        if self.faults:
            return self._stop(now)
        if self.stopped:
            self._take_over()
        known = self.odometry.known_at(stamp)
        status = self.controller.step(pose, dt, None if known is None else known.pose)
        self._last_command_time = now
        if status.nav is not None:
            self._nav = status.nav      # NavigationVariables: an immutable tuple of the four
        return status.command

    def on_stall(self, gap: float) -> None:
        """The node ran no callback for `gap` seconds, although it ticks every CHECK_PERIOD.

        Its process was not scheduled, or one callback took that long. The messages that
        came meanwhile still wait in the queues, so the gap beyond CHECK_PERIOD (when more
        than STALL_JITTER) is not the sources' silence: the timeouts do not count it. The
        node's own commands were as late, and the PLC bridge brakes 0.18 s after the last
        one. So a gap longer than a timeout, while there is a goal, is a fault of its own
        (not a stale input). It is kept until the fixes have agreed with the wheels for
        `pose_check.recovery_time`.
        """
        unheard = gap - CHECK_PERIOD
        if unheard <= STALL_JITTER:
            return
        if self._last_pose_time is not None:
            self._last_pose_time += unheard
        if self._last_feedback_time is not None:
            self._last_feedback_time += unheard
        if self._awaited_since is not None:
            self._awaited_since += unheard
        limit = min(self.config.pose_timeout, self.config.feedback_timeout)
        if gap > limit and self.controller.goal is not None and self._raise(
                STALL, f'controller stall: the node did not run for {gap:.2f} s, longer '
                f'than {limit:g} s (a loaded computer?); its commands were late as long'):
            self.pose_check.distrust()

    def _take_over(self) -> None:
        """Leave a fault stop: the rate limits start from what the truck really does."""
        self.stopped = False
        self.controller.restart()
        if self.measured is not None:
            self.controller.seed(DriveCommand(self.measured.v, self.measured.delta))

    def set_foreign_commander(self, who: str) -> None:
        """Another node publishes `drive_command` (the node reads the graph); '' when gone.

        The truck is not under this controller's command while it lasts: stop and say so.
        """
        if who:
            self._raise(FOREIGN, f'foreign commander: {who}')
        else:
            self.faults.pop(FOREIGN, None)

    def accept_pose(self) -> None:
        """An operator re-localised the truck: take the next fix as its pose."""
        self.pose_check.accept()

    def _interval(self, now: float, stamp_ns: int | None) -> float | None:
        """Seconds since the previous pose: by stamps where both have one, else by arrival."""
        if stamp_ns is not None and self._last_stamp_ns is not None:
            return (stamp_ns - self._last_stamp_ns) * 1e-9
        if self._last_pose_time is None:
            return None
        return now - self._last_pose_time

    @staticmethod
    def _stale(last: float | None, now: float, timeout: float) -> bool:
        return last is not None and now - last > timeout

    def _silent(self, last: float | None, now: float, timeout: float) -> bool:
        """Whether a stream has been silent for more than `timeout` at `now` [s].

        Since its last message; one never heard, since the first check that needed it (a goal
        that comes just before the first pose or feedback, as on a graph that starts, finds the
        truck standing: without a pose the controller commands nothing).
        """
        if last is None:
            if self._awaited_since is None:
                self._awaited_since = now
            last = self._awaited_since
        return now - last > timeout

    def _check_feedback(self, now: float) -> None:
        """No feedback while there is a goal (or since it stopped) is a fault."""
        timeout = self.config.feedback_timeout
        if self._last_feedback_time is None and self.controller.goal is None:
            return                        # nothing heard and nothing to do: no fault
        stale = self._silent(self._last_feedback_time, now, timeout)
        if stale and self._raise(STALE_FEEDBACK,
                                 f'stale feedback: no drive_feedback for more than {timeout:g} s'):
            self.pose_check.distrust()

    def on_tick(self, now: float) -> DriveCommand | None:
        """Called periodically: a stop command while any fault lasts, else None.

        Stale poses and stale feedback are found here.
        """
        timeout = self.config.pose_timeout
        if self._last_pose_time is None and self.controller.goal is None:
            return None                   # nothing heard yet and nothing to do: no fault
        if self._silent(self._last_pose_time, now, timeout):
            self._raise(STALE_POSE, f'stale pose: none for more than {timeout:g} s')
        self._check_feedback(now)
        if self.faults:
            # Every fault, a disagreeing pose too: fixes may come slower than T (a frozen
            # NAV200's repeats are not published), and the stop must not wait for them.
            return self._stop(now)
        return None

    def _raise(self, kind: str, message: str) -> bool:
        """Record a fault; True when it is new."""
        new = kind not in self.faults
        self.faults[kind] = message
        self.faults_seen += new
        return new

    def _stop(self, now: float) -> DriveCommand:
        """One command of the controlled stop, over the time since the last command."""
        dt = None if self._last_command_time is None else now - self._last_command_time
        self._last_command_time = now
        fresh = None if STALE_FEEDBACK in self.faults else self.measured
        self.stopped = True
        return self.controller.brake(dt, None if fresh is None else fresh.v)

    # --- status ------------------------------------------------------------------------

    @property
    def mode(self) -> Mode:
        """The truck's mode: stopped by fault while a fault lasts or its stop, else the phase's."""
        return Mode.STOPPED if self.faults or self.stopped else self.controller.mode

    def report(self) -> Report:
        """The controller's state for the status topic."""
        c = self.controller
        mode = self.mode.value
        rho, alpha, phi, heading = self._nav
        return Report(mode=mode, fault=self.fault, goal=c.goal, command=c.command, rho=rho,
                      alpha=alpha, phi=phi, distance_error=rho, heading_error=heading)
