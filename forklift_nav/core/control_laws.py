"""The configuration control laws of Section 3 and the gain condition of Section 4.

Every law is written once, for the "virtual" truck whose front is the direction of travel
(`navigation.virtual_angles`): forward, it is Theorem 1 / Theorem 2 as printed; backward, the
same construction applied to (alpha - pi, phi - pi) gives Corollary 1 / Corollary 2. The laws
return the drive-wheel speed v and steering angle delta through the virtual inputs
v1 = v cos(delta) and v2 = v sin(delta) of (42)-(45).

Misprints of the paper, derived again from the Lyapunov function (49) and kept here:

- (55): delta = -arctan(l N / (k_v1 rho cos(alpha))) has the wrong sign. With v1 = k_v1 rho
  cos(alpha) < 0 and v2 = +l N in Omega_rear, (43) gives delta = +arctan(l N / (k_v1 rho
  cos(alpha))). `test_control_laws` shows V of Corollary 1 rising with the printed sign.
- (79)-(80): +v'_2 inside the bracket contradicts (69), v2 = -l(... - v'_2), from which (71)
  and the proof follow. The (69) sign is used; with the printed one the robust term pushes V up.
- (83)-(84): v'_1 of (74) belongs to the virtual truck (alpha - pi, phi - pi), so in real
  coordinates v1 = k_v1 rho cos(alpha) - v'_1; (83) prints + v'_1. `configuration_law` flips
  u1 as a whole; `test_control_laws` shows the printed + v'_1 raising dV/dt.
- (73), (81), (85): w must be the direction in which v' enters dV/dt. From (70)-(72),
  dV/dt gains v'_1 (-rho cos a + (sin a / rho)(a'(1 + cos a) - phi)) + v'_2 cos(a) a'.
  We use w1 = rho times the first bracket (a positive scaling, so w . dV/dv' > 0 still holds and
  v' = -k_v3 w / |w| still lowers V, but w stays finite at rho -> 0) and w2 = cos(a) a'. The
  printed (73)/(81) has cos(a) sin(a) phi where sin(a) phi belongs, and (85) is garbled.
- (57)-(61): v = k_v1 |theta~| with delta = -(pi/2) sgn(theta~) gives d theta~/dt =
  -(k_v1 / l) theta~ (the printed (61), dtheta/dt = -k_v1 theta~, has lost both l and the sign).
  `turn_in_place` takes its own gain k_theta with v = k_theta l |theta~|, so that theta~
  decays at the rate k_theta; k_theta = k_v1 / l is the paper's (57).

One change to the laws themselves: alpha' = sin(alpha) - phi of (44) is computed with phi
saturated at +-phi_max < 1. For |phi| > 1, alpha' = 0 has no solution: the printed law turns
alpha past +-pi/2, where v1 = k_v1 rho cos(alpha) changes sign, the truck reverses and its wheel
swings across from one side to the other. In the kinematic model the wheel turns instantly and
that costs little; a real steering motor needs seconds per swing (`test_control_laws`), and in
the Monte Carlo of docs/results.md, runs without the saturation end outside the tolerance or
take far longer. With the saturation the truck
holds sin(alpha) near phi_max, cos(alpha) stays positive, phi decreases at
k_v1 cos(alpha) sin(alpha), and for |phi| <= phi_max the law is the paper's.
"""
from __future__ import annotations

from dataclasses import dataclass
import itertools
import math
from typing import NamedTuple

from forklift_nav.core.navigation import FORWARD, virtual_angles

SIDE_BAND = 0.2      # [rad] `keep_wheel_side`: v1 = v cos(delta) is then at most 20 % of v


class GainError(ValueError):
    """A gain set that breaks the conditions of Sections 3-4."""


@dataclass(frozen=True)
class Gains:
    """Gains of (44)-(45) and (74)-(75), the error bound k_bar and the sampling period T."""

    k_v1: float
    k_v2: float
    k_v3: float
    epsilon: float
    k_bar: float
    period: float
    k_theta: float
    phi_max: float

    def __post_init__(self) -> None:
        check_gains(self)


def check_gains(g: Gains) -> None:
    """Raise `GainError` unless 2 k_bar < 2 k_v1 < k_v2 < 1/T (Section 4) and the rest hold.

    2 k_v1 < k_v2 makes zeta_alpha > 0 (Theorem 1); 2 k_bar < 2 k_v1 makes the bracket of (76)
    positive; k_v2 < 1/T keeps eta of (91) positive; k_theta T < 1 keeps the sampled turn in
    place monotone.
    """
    for name in ('k_v1', 'k_v2', 'period', 'epsilon', 'k_theta'):
        if not getattr(g, name) > 0.0 or not math.isfinite(getattr(g, name)):
            raise GainError(f'{name} must be a positive finite number, got {getattr(g, name)}')
    if not (g.k_v3 >= 0.0 and g.k_bar >= 0.0):
        raise GainError(f'k_v3 and k_bar must be >= 0, got k_v3={g.k_v3}, k_bar={g.k_bar}')
    chain = [('2*k_bar', 2.0 * g.k_bar), ('2*k_v1', 2.0 * g.k_v1), ('k_v2', g.k_v2),
             ('1/T', 1.0 / g.period)]
    for (lo_name, lo), (hi_name, hi) in itertools.pairwise(chain):
        if not lo < hi:
            raise GainError(
                'Section 4 needs 2*k_bar < 2*k_v1 < k_v2 < 1/T, but '
                f'{lo_name} = {lo:g} is not < {hi_name} = {hi:g} '
                f'(k_bar={g.k_bar:g}, k_v1={g.k_v1:g}, k_v2={g.k_v2:g}, T={g.period:g})')
    if not g.phi_max > 0.0:
        raise GainError(f'phi_max must be > 0 (below 1 to leave alpha = +-pi/2), got '
                        f'{g.phi_max:g}')
    if not g.k_theta * g.period < 1.0:
        raise GainError(f'turning in place needs k_theta*T < 1, got {g.k_theta * g.period:g} '
                        f'(k_theta={g.k_theta:g}, T={g.period:g})')


class DriveCommand(NamedTuple):
    """Drive-wheel speed v [m/s] (negative backward) and steering angle delta [rad]."""

    v: float
    delta: float


def from_virtual_inputs(v1: float, v2: float, direction: int) -> DriveCommand:
    """(42)-(43): v = sgn(v1) sqrt(v1^2 + v2^2), delta = arctan(v2 / v1).

    Written with atan2 so that v1 = 0 gives delta = +-pi/2 (turning in place) and
    v cos(delta) = v1, v sin(delta) = v2 hold exactly; sgn(0) is the travel direction.
    """
    sign = 1.0 if v1 > 0.0 else -1.0 if v1 < 0.0 else float(direction)
    if v1 == 0.0 and v2 == 0.0:
        return DriveCommand(0.0, 0.0)
    return DriveCommand(sign * math.hypot(v1, v2), math.atan2(sign * v2, sign * v1))


def robust_terms(rho: float, alpha_v: float, phi_v: float, alpha_p: float, k_v3: float,
                 epsilon: float) -> tuple[float, float]:
    """v'_1, v'_2 of (74)-(75) with w in the corrected form (see the module docstring)."""
    c, s = math.cos(alpha_v), math.sin(alpha_v)
    w1 = -rho * rho * c + s * (alpha_p * (1.0 + c) - phi_v)
    w2 = c * alpha_p
    norm = math.hypot(w1, w2)
    if k_v3 * norm >= epsilon:
        scale = -k_v3 / norm                                       # (74)-(75), first case
    else:
        scale = -k_v3 * k_v3 / epsilon                             # boundary layer
    return scale * w1, scale * w2


def configuration_law(rho: float, alpha: float, phi: float, direction: int, gains: Gains,
                      wheelbase: float, robust: bool = True) -> DriveCommand:
    """Nominal (51)-(52), (54)-(55) or robust (79)-(80), (83)-(84) law for rho > 0.

    `direction` is FORWARD (goal in Omega_front, target (0, 0, 0)) or BACKWARD (Omega_rear,
    target (0, pi, pi)).
    """
    alpha_v, phi_v = virtual_angles(alpha, phi, direction)
    c = math.cos(alpha_v)
    phi_s = min(max(phi_v, -gains.phi_max), gains.phi_max)
    alpha_p = math.sin(alpha_v) - phi_s                           # alpha' of (44)
    u1 = gains.k_v1 * rho * c                                     # (44), sqrt(1-(a'+phi)^2)
    q = -(gains.k_v2 * alpha_p + gains.k_v1 * phi_v * c)          # (45): v2 / l
    if robust:
        v1_p, v2_p = robust_terms(rho, alpha_v, phi_v, alpha_p, gains.k_v3, gains.epsilon)
        u1 += v1_p                                                # (68)
        q += v2_p                                                 # (69)
    return from_virtual_inputs(direction * u1, wheelbase * q, direction)


def lyapunov(rho: float, alpha: float, phi: float, direction: int = FORWARD) -> float:
    """V of (49) (and of the proof of Corollary 1 for BACKWARD)."""
    alpha_v, phi_v = virtual_angles(alpha, phi, direction)
    alpha_p = math.sin(alpha_v) - phi_v
    return 0.5 * (rho * rho + alpha_p * alpha_p + phi_v * phi_v)


def keep_wheel_side(command: DriveCommand, delta_now: float) -> DriveCommand:
    """`command`, or where it would swing the wheel across near +-pi/2, its twin on this side.

    (v, delta) and (-v, delta -+ pi) drive the wheel alike, and within |delta| <= pi/2 the
    twin exists only at +-pi/2. Near alpha = +-pi/2, v1 = v cos(delta) is small and its sign,
    hence the side (43) puts the wheel on, flickers with the pose noise: the wheel then swings
    from one end to the other, a second each way at `limits.delta_rate_max`, while the truck
    waits for it (a start from beside the goal stood for 3 s in the Monte Carlo). So a
    command within SIDE_BAND of pi/2 on the other side than `delta_now` is taken as the wheel
    at pi/2 on its own side, driven so that v2 = v sin(delta) is kept; the v1 dropped is at
    most sin(SIDE_BAND) of v, for as long as the law stays that near pi/2.
    """
    if (abs(command.delta) < 0.5 * math.pi - SIDE_BAND or command.delta * delta_now >= 0.0):
        return command
    return DriveCommand(-command.v * abs(math.sin(command.delta)),
                        math.copysign(0.5 * math.pi, delta_now))


def turn_in_place(heading_error: float, k_theta: float, wheelbase: float,
                  delta_now: float = 0.0) -> DriveCommand:
    """Remarks 1 and 4, (57)-(58) and (86)-(87): rotate about O_b with the wheel across.

    The wheel at -(pi/2) sgn(theta~) driving forward and the wheel at +(pi/2) sgn(theta~)
    driving backward turn the truck the same way; the one nearer the present steering angle
    `delta_now` is taken, which saves up to a half turn of the steering motor.
    """
    if heading_error == 0.0:
        return DriveCommand(0.0, delta_now)
    delta = -0.5 * math.pi * math.copysign(1.0, heading_error)
    speed = k_theta * wheelbase * abs(heading_error)
    if abs(-delta - delta_now) < abs(delta - delta_now):
        return DriveCommand(-speed, -delta)
    return DriveCommand(speed, delta)
