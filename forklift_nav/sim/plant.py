"""The forklift of Section 2 with the values of Section 5.1: a plant for simulation and tests.

Two parts, so the PLC emulator can own the first one:

- `Actuators`: the inner loop of the PLC at 100 Hz, PD control (25)-(26) of the drive and
  steering motors (23)-(24), the wheel dynamics (19)-(22) and Stribeck friction (92)-(93).
- `Body`: the kinematics (16)-(18) of O_b, the midpoint of the front axle, with the slip angle
  of Section 5.1.

`PoseNoise` is the NAV200's bounded uniform error in one of the two readings of Section 5.1
(`NOISE_MODELS`). `Truck` joins the three. Every class steps one truck
(Python floats and `math`, fast for a single run) or many at once (numpy arrays, for Monte
Carlo): the equations are written once against a small math namespace `xp`.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from forklift_nav.core.drive_joints import DriveState
from forklift_nav.sim.parameters import NOISE_MODELS, PLANT_SIMULATOR


class _ScalarMath:
    """The few numpy functions the plant uses, for Python floats (10x faster than numpy)."""

    exp = staticmethod(math.exp)
    expm1 = staticmethod(math.expm1)
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    tanh = staticmethod(math.tanh)
    abs = staticmethod(abs)

    @staticmethod
    def sign(x: float) -> float:
        return (x > 0.0) - (x < 0.0)

    @staticmethod
    def clip(x: float, lo: float, hi: float) -> float:
        return lo if x < lo else hi if x > hi else x

    @staticmethod
    def where(cond: bool, a: float, b: float) -> float:
        return a if cond else b


SCALAR = _ScalarMath()


class _ArrayMath:
    """numpy for arrays, with a clip that is twice as fast as np.clip on small arrays."""

    exp, expm1, sin, cos, tanh = np.exp, np.expm1, np.sin, np.cos, np.tanh   # ufuncs
    abs, sign = np.abs, np.sign
    where = staticmethod(np.where)       # a plain function: it would bind as a method

    @staticmethod
    def clip(x: npt.NDArray[np.float64], lo: float, hi: float) -> npt.NDArray[np.float64]:
        return np.minimum(np.maximum(x, lo), hi)


ARRAY = _ArrayMath()


@dataclass(frozen=True)
class PlantParams:
    """Physical values of the truck; the values and their reasons live in the params file."""

    wheelbase: float
    wheel_radius: float
    mass: float
    inertia_body: float
    inertia_steer: float
    inertia_front: float
    inertia_rear: float
    front_wheel_radius: float
    motor_torque_constant: float
    motor_resistance: float
    motor_emf_constant: float
    emf_radius: float
    voltage_max: float
    kp_v: float
    kd_v: float
    kp_delta: float
    kd_delta: float
    inner_rate: float
    steer_stop: float
    friction_coulomb: float
    friction_stribeck: float
    stribeck_speed: float
    stribeck_rate: float
    friction_viscous: float
    slip_angle: float
    slip_rate_scale: float
    noise_xy: float
    noise_theta: float

    @classmethod
    def from_config(cls, path: Path | str | None = None, **overrides: Any) -> PlantParams:
        """The values a params file gives the `plant_simulator`, then `overrides`."""
        return cls.from_params(PLANT_SIMULATOR.resolve(path), **overrides)

    @classmethod
    def from_params(cls, params: Mapping[str, Any], **overrides: Any) -> PlantParams:
        """From the `plant.*` and `truck.*` values of the `plant_simulator`, then `overrides`."""
        names = {f.name for f in fields(cls)}
        values = {k.split('.', 1)[-1]: float(v) for k, v in params.items()
                  if k.split('.', 1)[-1] in names}
        values.update(overrides)
        return cls(**values)

    @property
    def inner_period(self) -> float:
        """H [s], one step of the PLC's loop."""
        return 1.0 / self.inner_rate


def stribeck_friction(rate: Any, coulomb: float, stribeck: float, scale: float,
                      viscous: float, xp: Any = SCALAR) -> Any:
    """Friction (92)-(93): Coulomb with a Stribeck dip and viscous damping, opposing `rate`.

    (92)-(93) print the whole bracket times sgn(v), with exp(-v/v_s) and the viscous term
    f^c v/r_r inside it. Both must be even in the speed for the friction to be odd, so this
    uses exp(-|v|/v_s) and the viscous term |v|/r_r inside (v/r_r after the sgn): as printed,
    the viscous part would push a reversing truck backwards, harder the faster it goes
    (`test_plant`). Its coefficient is the 0.5 N s the text lists, not the 1.2 N of the f^c the
    formula reuses. The viscous term is written per unit of `rate` (the caller scales v/r_r).
    """
    speed = xp.abs(rate)
    magnitude = coulomb - stribeck * (1.0 - xp.exp(-speed / scale)) + viscous * speed
    return magnitude * xp.sign(rate)


def first_order_gains(b: Any, h: float, xp: Any = SCALAR) -> tuple[Any, Any]:
    """Gains of the exact step of dx/dt = a - b x over h with a, b frozen (see `_first_order`).

    Written with expm1 so that b -> 0 (or slightly negative) stays accurate.
    """
    bh = b * h
    small = xp.abs(bh) < 1e-9
    safe_bh = xp.where(small, 1.0, bh)
    gain = xp.where(small, h, -xp.expm1(-safe_bh) / xp.where(small, 1.0, b))  # (1-e^-bh)/b
    # mean = (1/h) * integral: x_inf + (x0 - x_inf) * gain / h, expanded to avoid a/b.
    mean_gain = xp.where(small, 0.5 * h, (h - gain) / safe_bh)
    return gain, mean_gain


def _first_order(x0: Any, a: Any, b: Any, gains: tuple[Any, Any]) -> tuple[Any, Any]:
    """(x(h), mean of x over h) for dx/dt = a - b x from x0, with `first_order_gains(b, h)`."""
    slope = a - b * x0
    return x0 + slope * gains[0], x0 + slope * gains[1]


class Actuators:
    """Drive and steering of the rear wheel under the PLC's 100 Hz PD loops (19)-(33).

    State: wheel speed v [m/s], steering angle delta [rad] and rate [rad/s], the drive wheel's
    rotation [rad]. The PD terms use the encoder differences of the last PLC step, as a PLC
    does; the motor voltage is held between PLC steps and saturates at `voltage_max`.
    """

    def __init__(self, params: PlantParams, n: int | None = None) -> None:
        self.p = params
        self.xp: Any = SCALAR if n is None else ARRAY
        zero: Any = 0.0 if n is None else np.zeros(n)     # floats, or arrays for a batch
        self.v = zero
        self.delta = zero
        self.delta_rate = zero
        self.wheel_angle = zero
        self._v_prev = zero
        self._delta_prev = zero
        self.u_v = zero
        self.u_delta = zero
        # The steering's time constant does not change: its step gains are computed once.
        self._b_delta = (params.motor_torque_constant / params.motor_resistance
                         * params.motor_emf_constant / params.inertia_steer)
        self._steer_gains = first_order_gains(self._b_delta, params.inner_period)

    def drive_state(self, i: int | None = None) -> DriveState:
        """What the PLC reports of the wheel (of truck `i` of a batch): `drive_feedback`."""
        def at(x: Any) -> float:
            return float(x) if i is None else float(x[i])

        return DriveState(at(self.v), at(self.delta), at(self.delta_rate), at(self.wheel_angle))

    def step(self, v_d: Any, delta_d: Any) -> tuple[Any, Any]:
        """One PLC period with set points (v_d, delta_d); return the period's mean (v, delta)."""
        p, xp, h = self.p, self.xp, self.p.inner_period
        k_mr = p.motor_torque_constant / p.motor_resistance
        # Drive inertia (21): with the wheel across (delta = +-pi/2) it is 8 times smaller
        # than straight ahead.
        cos_d, sin_d = xp.cos(self.delta), xp.sin(self.delta)
        inertia_front = p.inertia_front / p.front_wheel_radius ** 2
        inertia_body = p.inertia_body / p.wheelbase ** 2
        m1 = p.wheel_radius * ((p.mass + inertia_front) * cos_d ** 2
                               + inertia_body * sin_d ** 2 + p.inertia_rear)
        m1_straight = p.wheel_radius * (p.mass + inertia_front + p.inertia_rear)

        # PD (25)-(26), derivatives from the encoders over the last period. The drive gains
        # are those at delta = 0, scheduled by m1(delta) / m1(0): the loop gain per period,
        # about h kp_v k_m / (R_m m1), is 0.94 straight ahead but 7.5 with the wheel across,
        # where a fixed gain diverges; the paper's kp_v = 400 (gain 1.9) barely damps at all.
        v_dot = (self.v - self._v_prev) / h
        delta_dot = (self.delta - self._delta_prev) / h
        self._v_prev, self._delta_prev = self.v, self.delta
        schedule = m1 / m1_straight
        self.u_v = xp.clip(schedule * (p.kp_v * (v_d - self.v) - p.kd_v * v_dot),
                           -p.voltage_max, p.voltage_max)
        self.u_delta = xp.clip(p.kp_delta * (delta_d - self.delta) - p.kd_delta * delta_dot,
                               -p.voltage_max, p.voltage_max)

        # Drive (19), (22)-(23): m1 dv/dt = k_mr (u_v - k_emf v / r_tau) - c1 v - r_r f_v.
        c1 = (p.wheel_radius * (inertia_body - inertia_front - p.mass)
              * cos_d * sin_d * self.delta_rate)
        f_v = stribeck_friction(self.v, p.friction_coulomb, p.friction_stribeck,
                                p.stribeck_speed, p.friction_viscous / p.wheel_radius, xp)
        a_v = (k_mr * self.u_v - p.wheel_radius * f_v) / m1
        b_v = (k_mr * p.motor_emf_constant / p.emf_radius + c1) / m1
        v1, v_mean = _first_order(self.v, a_v, b_v, first_order_gains(b_v, h, xp))

        # Steering (20), (24): I_delta d2delta/dt2 = k_mr (u_delta - k_emf ddelta/dt) - f_delta.
        f_delta = stribeck_friction(self.delta_rate, p.friction_coulomb, p.friction_stribeck,
                                    p.stribeck_rate, p.friction_viscous, xp)
        a_d = (k_mr * self.u_delta - f_delta) / p.inertia_steer
        rate1, rate_mean = _first_order(self.delta_rate, a_d, self._b_delta, self._steer_gains)
        delta1 = self.delta + rate_mean * h
        at_stop = xp.abs(delta1) > p.steer_stop
        delta1 = xp.clip(delta1, -p.steer_stop, p.steer_stop)
        rate1 = xp.where(at_stop, 0.0, rate1)

        delta_mean = 0.5 * (self.delta + delta1)
        self.v, self.delta, self.delta_rate = v1, delta1, rate1
        self.wheel_angle = self.wheel_angle + v_mean * h / p.wheel_radius
        return v_mean, delta_mean


class Body:
    """Pose of O_b under the kinematics (16)-(18), with the slip angle of Section 5.1.

    The velocity of O_b is turned by the slip angle beta = -slip sgn(dtheta/dt); the sign is
    smoothed as tanh(dtheta/dt / slip_rate_scale) so that a truck driving straight (dtheta/dt
    within rounding of zero) does not slip by the full 0.1 rad.
    """

    def __init__(self, params: PlantParams, x: Any, y: Any, theta: Any,
                 slip: bool = True) -> None:
        self.p = params
        self.xp: Any = SCALAR if isinstance(x, float) else ARRAY
        self.x, self.y, self.theta = x, y, theta
        self.slip = slip

    def advance(self, v: Any, delta: Any, h: float) -> None:
        """Move over h seconds with wheel speed v and steering angle delta (held)."""
        xp, p = self.xp, self.p
        theta_rate = -(v / p.wheelbase) * xp.sin(delta)                       # (18)
        heading = self.theta + 0.5 * theta_rate * h
        if self.slip:
            heading = heading - p.slip_angle * xp.tanh(theta_rate / p.slip_rate_scale)
        ds = v * xp.cos(delta) * h
        self.x = self.x + ds * xp.cos(heading)                                # (16)
        self.y = self.y + ds * xp.sin(heading)                                # (17)
        self.theta = self.theta + theta_rate * h


class PoseNoise:
    """The NAV200's error of Section 5.1: uniform within (noise_xy, noise_xy, noise_theta).

    The paper gives "random signals with bounds" and no more; two readings of it:

    - `per-sample`: a fresh draw for every reading (white noise);
    - `bias`: one draw per run (per truck of a batch) from the seed, held for every reading:
      a constant offset, like a reflector map surveyed a little off. The laws then settle on
      the measured goal, i.e. the true pose ends at minus the offset.

    Only the bias reading reproduces the paper's figures (docs/results.md).
    """

    def __init__(self, params: PlantParams, model: str = 'per-sample', seed: int | None = 0,
                 n: int | None = None) -> None:
        if model not in NOISE_MODELS:
            raise ValueError(f"noise model must be one of {', '.join(NOISE_MODELS)}, "
                             f'not {model!r}')
        self.model = model
        self._bounds = (params.noise_xy, params.noise_xy, params.noise_theta)
        self._rng = np.random.default_rng(seed)
        self._n = n
        self.bias = self._draw() if model == 'bias' else None

    def _draw(self) -> tuple[Any, Any, Any]:
        u = self._rng.uniform(-1.0, 1.0, 3 if self._n is None else (3, self._n))
        if self._n is None:
            u = u.tolist()      # Python floats: the scalar plant stays in `math`
        return tuple(bound * ui for bound, ui in zip(self._bounds, u, strict=True))

    def select(self, keep: np.ndarray) -> None:
        """Keep the noise of the trucks of a batch where `keep` is True (`Truck.select`)."""
        self._n = int(np.count_nonzero(keep))
        if self.bias is not None:
            self.bias = tuple(b[keep] for b in self.bias)

    def apply(self, x: Any, y: Any, theta: Any) -> tuple[Any, Any, Any]:
        """The reading of the true pose (x, y, theta)."""
        dx, dy, dtheta = self.bias if self.bias is not None else self._draw()
        return x + dx, y + dy, theta + dtheta


class Truck:
    """The whole plant: `Actuators` + `Body` + the NAV200's `PoseNoise`.

    `pose` is one (x, y, theta) of floats, or three arrays of length n for a batch.
    """

    def __init__(self, params: PlantParams, pose: Any, *, slip: bool = True,
                 noise: bool = True, noise_model: str = 'per-sample',
                 seed: int | None = 0) -> None:
        x, y, theta = pose
        batch = not isinstance(x, (int, float))
        n = len(x) if batch else None
        as_state = (lambda a: np.asarray(a, dtype=float).copy()) if batch else float
        self.p = params
        self.actuators = Actuators(params, n)
        self.body = Body(params, as_state(x), as_state(y), as_state(theta), slip)
        # The wheel odometry: O_b dead-reckoned from the encoders, without the slip they cannot
        # see, from the origin of its `odom` frame (`read_odometry`).
        origin = (lambda: np.zeros(n)) if n is not None else float
        self.odometry = Body(params, origin(), origin(), origin(), slip=False)
        self._encoders = (self.actuators.wheel_angle, self.actuators.delta)
        # Built (and the model checked) even without noise: a bad name fails alike either way.
        self.pose_noise = PoseNoise(params, noise_model, seed, n)
        self.noise = noise
        self.n = n
        self.time = 0.0

    @property
    def pose(self) -> tuple[Any, Any, Any]:
        """True pose (x, y, theta) of O_b; theta is not wrapped."""
        return self.body.x, self.body.y, self.body.theta

    def select(self, keep: np.ndarray) -> None:
        """Keep only the trucks of a batch where `keep` is True (the others are done).

        The noise of the trucks kept goes on from the same generator, drawn for fewer trucks.
        """
        for part, names in ((self.actuators, ('v', 'delta', 'delta_rate', 'wheel_angle',
                                              '_v_prev', '_delta_prev', 'u_v', 'u_delta')),
                            (self.body, ('x', 'y', 'theta')),
                            (self.odometry, ('x', 'y', 'theta'))):
            for name in names:
                setattr(part, name, getattr(part, name)[keep])
        wheel_angle, delta = self._encoders
        self._encoders = (wheel_angle[keep], delta[keep])
        self.pose_noise.select(keep)
        self.n = int(np.count_nonzero(keep))

    def read_odometry(self) -> tuple[Any, Any, Any]:
        """The wheel odometry's pose (x, y, theta) of O_b in its `odom` frame, now.

        Integrated from the encoders since the last read as `core.odometry.WheelOdometry`
        does from `drive_feedback`: the wheel's roll r_r d_phi at the mean steering angle,
        by (16)-(18) (`Body.advance` over one unit of time with that roll as the speed).
        """
        a = self.actuators
        wheel_angle, delta = self._encoders
        self.odometry.advance(self.p.wheel_radius * (a.wheel_angle - wheel_angle),
                              0.5 * (delta + a.delta), 1.0)
        self._encoders = (a.wheel_angle, a.delta)
        return self.odometry.x, self.odometry.y, self.odometry.theta

    def step(self, v_d: Any, delta_d: Any) -> None:
        """Advance one PLC period with the set points held."""
        v, delta = self.actuators.step(v_d, delta_d)
        self.body.advance(v, delta, self.p.inner_period)
        self.time += self.p.inner_period

    def measure(self) -> tuple[Any, Any, Any]:
        """A NAV200 reading: the true pose with the `PoseNoise` (exact without noise)."""
        return self.pose_noise.apply(*self.pose) if self.noise else self.pose
