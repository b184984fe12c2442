"""What the truck can do: speed, acceleration, steering angle and steering rate limits.

The law asks for a velocity of O_b, (v1, v2) = (v cos delta, v sin delta). A steering wheel that
cannot turn instantly points elsewhere for a while; the truck then drives slower the further
the wheel is from where the law wants it, and not at all beyond `steering_error_max`, so it
never follows a curvature the law did not ask for (turning in place starts only once the wheel
is across). Speed limits scale v and leave delta, hence the curvature -tan(delta)/l of the
path, as it is: v and delta are never clipped independently of each other.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from forklift_nav.core.control_laws import DriveCommand


@dataclass(frozen=True)
class Limits:
    """The truck's limits.

    |v| <= v_max [m/s], |dv/dt| <= a_max [m/s^2], |delta| <= delta_max [rad],
    |d delta/dt| <= delta_rate_max [rad/s], no speed at a steering error of
    steering_error_max [rad], |dtheta/dt| <= turn_rate_max [rad/s] when turning in place; a
    stop (fault, cancel) decelerates at fault_deceleration [m/s^2].
    """

    v_max: float
    a_max: float
    delta_max: float
    delta_rate_max: float
    steering_error_max: float
    turn_rate_max: float
    fault_deceleration: float

    def __post_init__(self) -> None:
        for name in ('v_max', 'a_max', 'delta_max', 'delta_rate_max', 'steering_error_max',
                     'turn_rate_max', 'fault_deceleration'):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f'limit {name} must be a positive finite number, got {value}')
        if self.delta_max > 0.5 * math.pi + 1e-3:
            raise ValueError(f'delta_max {self.delta_max} exceeds pi/2: the laws never need it')


def limit_command(wanted: DriveCommand, previous: DriveCommand, limits: Limits,
                  period: float) -> DriveCommand:
    """The command nearest to `wanted` that the truck can follow one period after `previous`."""
    # Steering: angle limit, then rate limit from where the wheel was commanded last.
    delta = previous.delta + clamp(clamp(wanted.delta, limits.delta_max) - previous.delta,
                                   limits.delta_rate_max * period)
    # Speed: scheduled on the steering error, then the speed limit, then the acceleration
    # limit; each only scales v.
    cos_max = math.cos(limits.steering_error_max)
    schedule = (math.cos(wanted.delta - delta) - cos_max) / (1.0 - cos_max)
    v = clamp(wanted.v * schedule, limits.v_max) if schedule > 0.0 else 0.0
    v = previous.v + clamp(v - previous.v, limits.a_max * period)
    return DriveCommand(v, delta)


def braking_speed(distance: float, a_max: float, period: float) -> float:
    """The largest wheel speed from which the truck stops within `distance` [m] of roll.

    Held for the coming period, then brought down by a_max T a period: v T + v^2 / (2 a_max)
    of roll in all, the staircase's v T / 2 covering the PLC's PD, half a period behind. A
    larger allowance (1.5 v T) makes the last centimetres of every drive and turn creep, and
    with this one no drive overshoots so that it ends further from the goal (test_controller).
    """
    return a_max * (math.sqrt(period ** 2 + 2.0 * distance / a_max) - period)


def travel_time(distance: float, v_max: float, a_max: float) -> float:
    """[s] to cover `distance` [m] from standstill to standstill at |v| <= v_max, |a| <= a_max."""
    if distance * a_max <= v_max ** 2:            # a triangle: v_max is never reached
        return 2.0 * math.sqrt(distance / a_max)
    return distance / v_max + v_max / a_max


def clamp(value: float, bound: float) -> float:
    """`value` within [-bound, bound] (written out: the controller's hot path calls it)."""
    return bound if value > bound else -bound if value < -bound else value


def stop_command(previous: DriveCommand, limits: Limits, period: float,
                 measured_v: float | None = None) -> DriveCommand:
    """One period of a controlled stop: v towards 0 at `fault_deceleration`, the wheel held.

    A category-1 stop in the sense of ISO 3691-4: the drive brakes the truck under control
    (from 1.5 m/s at 1.5 m/s^2: 1 s, 0.75 m), then stands; the PLC's e-stop chain and its
    watchdog act on their own (docs/plc-protocol.md). A truck already slower than the ramp
    (`measured_v`: the PLC bridge braked while the controller stalled, a trip) is followed
    down, never asked to speed up to it: the bridge re-arms toward any set point at a_max.
    """
    v = slew(previous.v, 0.0, limits.fault_deceleration * period)
    return DriveCommand(v if measured_v is None else toward_zero(v, measured_v),
                        previous.delta)


def toward_zero(current: float, target: float) -> float:
    """The speed nearer standstill of the two (0 if they have opposite signs).

    A stop is never delayed: the part of a change that slows the wheel down is taken at once.
    """
    if current * target <= 0.0:
        return 0.0
    return current if abs(current) < abs(target) else target


def slew(current: float, target: float, max_step: float) -> float:
    """`target`, but no further than `max_step` from `current` (a symmetric rate limit)."""
    if abs(target - current) <= max_step:
        return target                   # exactly: a ramp that has met its target has ended
    return current + (max_step if target > current else -max_step)
