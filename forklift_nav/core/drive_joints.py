"""The drive `JointState` convention of `drive_command` and `drive_feedback` (docs/nodes.md).

Two joints, always found by name, never by position in the arrays:

- the steering joint: position = steering angle delta [rad, REP-103: positive turns the wheel
  left], velocity = its rate [rad/s];
- the traction joint: velocity = drive-wheel speed [rad/s] = v / r_r, position = the wheel's
  angle [rad] (feedback only).

A command fills only the steering position and the traction velocity and leaves NaN in the
other fields, as ros2_controllers' tricycle controller does. Plain Python, no ROS: the message
itself is built and read by `forklift_nav.ros.messages`.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any, NamedTuple

# The kinds of refusal of a drive command, as counted in /diagnostics.
REFUSAL_KINDS = ('malformed', 'unknown_joint', 'not_finite', 'out_of_range')


class JointStateRefused(ValueError):
    """A drive JointState that is not used; `kind` is one of `REFUSAL_KINDS`."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class JointArrays(NamedTuple):
    """The name, position and velocity arrays of a JointState."""

    name: list[str]
    position: list[float]
    velocity: list[float]


class DriveState(NamedTuple):
    """What `drive_feedback` says: wheel speed at the ground and the steering, in SI units."""

    v: float             # [m/s] drive-wheel ground speed, v = omega r_r
    delta: float         # [rad] steering angle
    delta_rate: float    # [rad/s]
    wheel_angle: float   # [rad] drive wheel's angle (running total)


@dataclass(frozen=True)
class DriveJoints:
    """The two joint names and the wheel radius that turns wheel speed into ground speed."""

    steering: str
    traction: str
    wheel_radius: float            # r_r [m]

    def __post_init__(self) -> None:
        if not self.steering or not self.traction or self.steering == self.traction:
            raise ValueError(f'joint names must be non-empty and distinct, not '
                             f'{self.steering!r} and {self.traction!r}')

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> DriveJoints:
        """From a node's `steering_joint`, `traction_joint` and `truck.wheel_radius`."""
        return cls(params['steering_joint'], params['traction_joint'],
                   params['truck.wheel_radius'])

    def command(self, v: float, delta: float) -> JointArrays:
        """The arrays of a drive command: v [m/s] and delta [rad]."""
        return JointArrays([self.steering, self.traction], [delta, math.nan],
                           [math.nan, v / self.wheel_radius])

    def feedback(self, state: DriveState) -> JointArrays:
        """The arrays of drive feedback."""
        return JointArrays([self.steering, self.traction], [state.delta, state.wheel_angle],
                           [state.delta_rate, state.v / self.wheel_radius])

    def locate(self, names: Sequence[str], positions: Sequence[float],
               velocities: Sequence[float], efforts: Sequence[float] = ()) -> tuple[int, int]:
        """(steering, traction) indices in the arrays, or `JointStateRefused`."""
        n = len(names)
        if len(positions) != n or len(velocities) != n or len(efforts) not in (0, n):
            raise JointStateRefused('malformed', f'{n} names but {len(positions)} positions, '
                                    f'{len(velocities)} velocities, {len(efforts)} efforts')
        unknown = sorted(set(names) - {self.steering, self.traction})
        if unknown:
            raise JointStateRefused('unknown_joint', f'unknown joint(s) {unknown}; expected '
                                    f'{self.steering!r} and {self.traction!r}')
        if len(set(names)) != n or n != 2:
            raise JointStateRefused('malformed', f'needs {self.steering!r} and '
                                    f'{self.traction!r} once each, got {list(names)}')
        names = list(names)
        return names.index(self.steering), names.index(self.traction)

    def read_command(self, names: Sequence[str], positions: Sequence[float],
                     velocities: Sequence[float],
                     efforts: Sequence[float] = ()) -> tuple[float, float]:
        """(v [m/s], delta [rad]) of a drive command, or `JointStateRefused`.

        The other fields are ignored (NaN by convention). Nothing is clipped: the range is
        the receiver's to check.
        """
        steer, traction = self.locate(names, positions, velocities, efforts)
        delta, omega = float(positions[steer]), float(velocities[traction])
        if not (math.isfinite(delta) and math.isfinite(omega)):
            raise JointStateRefused('not_finite', f'steering position {delta}, traction '
                                    f'velocity {omega} rad/s')
        return omega * self.wheel_radius, delta

    def read_feedback(self, names: Sequence[str], positions: Sequence[float],
                      velocities: Sequence[float],
                      efforts: Sequence[float] = ()) -> DriveState:
        """The `DriveState` of drive feedback, or `JointStateRefused`."""
        steer, traction = self.locate(names, positions, velocities, efforts)
        state = DriveState(float(velocities[traction]) * self.wheel_radius,
                           float(positions[steer]), float(velocities[steer]),
                           float(positions[traction]))
        if not (math.isfinite(state.v) and math.isfinite(state.delta)):
            raise JointStateRefused('not_finite', f'steering angle {state.delta}, wheel '
                                    f'speed {state.v} m/s')
        return state
