"""The laws of Section 3, their misprints, and the gain condition of Section 4."""
import dataclasses
import itertools
import math

from kinematic_loop import GAINS, lyapunov_along, PLANT, start_pose
import numpy as np
import pytest

from forklift_nav.core.control_laws import (
    check_gains,
    configuration_law,
    DriveCommand,
    from_virtual_inputs,
    GainError,
    Gains,
    keep_wheel_side,
    robust_terms,
    SIDE_BAND,
    turn_in_place,
)
from forklift_nav.core.geometry import Pose2D, wrap_angle
from forklift_nav.core.limits import limit_command, Limits
from forklift_nav.core.navigation import (
    BACKWARD,
    FORWARD,
    goal_region,
    navigation_variables,
    virtual_angles,
)
from forklift_nav.sim.plant import Body

L = PLANT.wheelbase
RNG = np.random.default_rng(20261214)
LIMITS = Limits(v_max=1.5, a_max=1.0, delta_max=0.5 * math.pi, delta_rate_max=1.5,
                steering_error_max=0.35, turn_rate_max=0.6, fault_deceleration=1.5)


def law(robust: bool = False, gains: Gains = GAINS):
    def command(rho, alpha, phi, direction):
        return configuration_law(rho, alpha, phi, direction, gains, L, robust)
    return command


def v_dot(rho, alpha, phi, direction, cmd: DriveCommand) -> float:
    """dV/dt of (49) under the kinematics (39)-(41) for a command held at this state."""
    v, delta = cmd
    rho_dot = -v * math.cos(alpha) * math.cos(delta)                              # (39)
    alpha_dot = (v / rho) * math.sin(alpha) * math.cos(delta) + (v / L) * math.sin(delta)
    phi_dot = -(v / rho) * math.sin(alpha) * math.cos(delta)                      # (41)
    a, p = virtual_angles(alpha, phi, direction)
    alpha_p = math.sin(a) - p
    return rho * rho_dot + alpha_p * (math.cos(a) * alpha_dot - phi_dot) + p * phi_dot


def random_states(n: int, direction: int, phi_bound: float = 0.85):
    """(rho, alpha, phi) with the virtual alpha in (-1.4, 1.4) and |virtual phi| < phi_bound."""
    for _ in range(n):
        rho = RNG.uniform(0.05, 5.0)
        a, p = RNG.uniform(-1.4, 1.4), RNG.uniform(-phi_bound, phi_bound)
        if direction == BACKWARD:
            a, p = wrap_angle(a + math.pi), wrap_angle(p + math.pi)
        yield rho, a, p


# --- Section 4: the sampled-data gain condition ---------------------------------------------

@pytest.mark.parametrize('k_v1, epsilon', [(0.5, 0.005), (0.3, 0.01)])
def test_the_papers_gains_pass(k_v1, epsilon):
    check_gains(dataclasses.replace(GAINS, k_v1=k_v1, epsilon=epsilon))


@pytest.mark.parametrize('changes, words', [
    ({'k_bar': 0.6}, '2*k_bar = 1.2 is not < 2*k_v1 = 1'),
    ({'k_v2': 0.9}, '2*k_v1 = 1 is not < k_v2 = 0.9'),
    ({'k_v2': 12.0}, 'k_v2 = 12 is not < 1/T = 10'),
    ({'period': 0.25}, 'k_v2 = 5 is not < 1/T = 4'),
    ({'k_theta': 11.0}, 'k_theta*T < 1'),
    ({'k_v1': -0.5}, 'k_v1 must be a positive'),
    ({'epsilon': float('nan')}, 'epsilon must be a positive'),
])
def test_a_gain_set_breaking_section_4_is_refused_with_the_inequality(changes, words):
    with pytest.raises(GainError, match=words.replace('*', r'\*')):
        dataclasses.replace(GAINS, **changes)


# --- (42)-(45) and the nominal laws -----------------------------------------------------------

def test_virtual_inputs_give_back_v1_and_v2():
    for v1, v2 in RNG.uniform(-3, 3, (200, 2)):
        v, delta = from_virtual_inputs(v1, v2, FORWARD)
        assert v * math.cos(delta) == pytest.approx(v1, abs=1e-12)
        assert v * math.sin(delta) == pytest.approx(v2, abs=1e-12)
        assert abs(delta) <= 0.5 * math.pi
    assert from_virtual_inputs(0.0, 1.0, BACKWARD) == DriveCommand(-1.0, -0.5 * math.pi)


def test_forward_nominal_law_is_51_52_as_printed():
    k1, k2 = GAINS.k_v1, GAINS.k_v2
    for rho, alpha, phi in random_states(200, FORWARD):
        n = k2 * math.sin(alpha) - (k2 - k1 * math.cos(alpha)) * phi
        v51 = math.sqrt((k1 * rho * math.cos(alpha)) ** 2 + L ** 2 * n ** 2)
        delta52 = -math.atan(L * n / (k1 * rho * math.cos(alpha)))
        v, delta = configuration_law(rho, alpha, phi, FORWARD, GAINS, L, robust=False)
        assert v == pytest.approx(v51) and delta == pytest.approx(delta52)


def test_backward_nominal_law_is_54_with_the_sign_of_55_corrected():
    k1, k2 = GAINS.k_v1, GAINS.k_v2
    for rho, alpha, phi in random_states(200, BACKWARD):
        n = k2 * math.sin(alpha) + (k2 + k1 * math.cos(alpha)) * wrap_angle(phi - math.pi)
        v54 = -math.sqrt((k1 * rho * math.cos(alpha)) ** 2 + L ** 2 * n ** 2)
        delta55_printed = -math.atan(L * n / (k1 * rho * math.cos(alpha)))
        v, delta = configuration_law(rho, alpha, phi, BACKWARD, GAINS, L, robust=False)
        assert v == pytest.approx(v54)
        assert delta == pytest.approx(-delta55_printed)


def test_83_adds_v1_prime_in_real_coordinates_where_the_proof_subtracts_it():
    """Backward, the robust v'_1 enters as -v'_1 in real coordinates; (83)'s +v'_1 raises V."""
    raised = 0
    for rho, alpha, phi in random_states(2000, BACKWARD, phi_bound=0.9):
        a, p = virtual_angles(alpha, phi, BACKWARD)
        v1_p, _ = robust_terms(rho, a, p, math.sin(a) - p, GAINS.k_v3, GAINS.epsilon)
        ours = configuration_law(rho, alpha, phi, BACKWARD, GAINS, L, robust=True)
        assert ours.v * math.cos(ours.delta) == pytest.approx(
            GAINS.k_v1 * rho * math.cos(alpha) - v1_p, abs=1e-12)
        printed = from_virtual_inputs(GAINS.k_v1 * rho * math.cos(alpha) + v1_p,   # (83)
                                      ours.v * math.sin(ours.delta), BACKWARD)
        nominal = configuration_law(rho, alpha, phi, BACKWARD, GAINS, L, robust=False)
        raised += (v_dot(rho, alpha, phi, BACKWARD, printed)
                   > v_dot(rho, alpha, phi, BACKWARD, nominal) + 1e-9)
    assert raised > 0


# --- Lyapunov: V of (49) along sampled noise-free trajectories --------------------------------

@pytest.mark.parametrize('direction', [FORWARD, BACKWARD])
@pytest.mark.parametrize('robust', [False, True])
def test_v_decreases_along_sampled_trajectories(direction, robust):
    for rho, alpha, phi in random_states(25, FORWARD):
        values = lyapunov_along(law(robust), start_pose(rho, alpha, phi, direction),
                                direction)
        assert values[-1] < 1e-3 * values[0]
        assert all(b <= a for a, b in itertools.pairwise(values)), (rho, alpha, phi)


def test_the_printed_sign_of_55_drives_v_up():
    def printed_55(rho, alpha, phi, direction):
        v, delta = configuration_law(rho, alpha, phi, direction, GAINS, L, robust=False)
        return DriveCommand(v, -delta)
    for start in [(3.0, 0.3, 0.2), (2.0, -0.5, 0.4)]:
        values = lyapunov_along(printed_55, start_pose(*start, BACKWARD), BACKWARD)
        assert values[-1] > values[0] > 2.0 * min(values)    # approaches, then diverges


@pytest.mark.parametrize('direction', [FORWARD, BACKWARD])
def test_the_robust_term_never_raises_dv_dt(direction):
    for rho, alpha, phi in random_states(2000, direction, phi_bound=0.9):
        nominal = configuration_law(rho, alpha, phi, direction, GAINS, L, robust=False)
        robust = configuration_law(rho, alpha, phi, direction, GAINS, L, robust=True)
        gain = v_dot(rho, alpha, phi, direction, robust) - v_dot(rho, alpha, phi, direction,
                                                                 nominal)
        assert gain <= 1e-9, (rho, alpha, phi)


def _robust_with(v1_p, v2_p, rho, alpha, phi):
    """The law of (68)-(69) forward, with the given v'_1, v'_2."""
    c, alpha_p = math.cos(alpha), math.sin(alpha) - phi
    u1 = GAINS.k_v1 * rho * c + v1_p
    q = -(GAINS.k_v2 * alpha_p + GAINS.k_v1 * phi * c) + v2_p
    return from_virtual_inputs(u1, L * q, FORWARD)


def test_the_printed_sign_of_v2_prime_in_79_80_raises_dv_dt():
    raised = 0
    for rho, alpha, phi in random_states(500, FORWARD):
        alpha_p = math.sin(alpha) - phi
        v1_p, v2_p = robust_terms(rho, alpha, phi, alpha_p, GAINS.k_v3, GAINS.epsilon)
        nominal = _robust_with(0.0, 0.0, rho, alpha, phi)
        printed = _robust_with(v1_p, -v2_p, rho, alpha, phi)    # (79)-(80): +v'_2 vs (69)
        raised += v_dot(rho, alpha, phi, FORWARD, printed) > v_dot(rho, alpha, phi, FORWARD,
                                                                  nominal) + 1e-9
    assert raised > 0


def test_the_printed_w_of_81_can_raise_dv_dt():
    raised = 0
    for rho, alpha, phi in random_states(2000, FORWARD):
        c, s = math.cos(alpha), math.sin(alpha)
        alpha_p = s - phi
        w1 = c * (-rho ** 2 + (alpha_p ** 2 - phi ** 2)) + s * alpha_p          # (81)
        w2 = c * alpha_p
        norm = math.hypot(w1, w2)
        if GAINS.k_v3 * norm < GAINS.epsilon:
            continue
        printed = _robust_with(-GAINS.k_v3 * w1 / norm, -GAINS.k_v3 * w2 / norm,
                               rho, alpha, phi)
        nominal = _robust_with(0.0, 0.0, rho, alpha, phi)
        raised += v_dot(rho, alpha, phi, FORWARD, printed) > v_dot(rho, alpha, phi, FORWARD,
                                                                  nominal) + 1e-9
    assert raised > 0


def test_the_robust_law_stays_bounded_with_noise_and_slip():
    """Theorem 2: uniformly bounded, not convergent, under noise and slip (kinematics only)."""
    goal = Pose2D(0.0, 0.0, 0.0)
    for seed in range(5):
        rng = np.random.default_rng(seed)
        body = Body(PLANT, 3.0, 3.0, 0.0, slip=True)
        rhos = []
        for _ in range(600):
            noise = rng.uniform(-1, 1, 3) * (0.01, 0.01, 0.001)
            measured = Pose2D(body.x + noise[0], body.y + noise[1], body.theta + noise[2])
            nav = navigation_variables(measured, goal)
            cmd = configuration_law(nav.rho, nav.alpha, nav.phi, goal_region(nav.alpha),
                                    GAINS, L, robust=True)
            for _ in range(10):
                body.advance(cmd.v, cmd.delta, 0.01)
            rhos.append(math.hypot(body.x, body.y))
        assert max(rhos[300:]) < 0.5          # after 30 s: bounded near the goal
        assert max(rhos) < 4.5                # never far beyond the start (4.24 m)


# --- Remarks 1, 4 and the phi saturation ------------------------------------------------------

def test_turning_in_place_decays_the_heading_error_at_k_theta():
    body = Body(PLANT, 0.0, 0.0, 1.0, slip=False)
    cmd = DriveCommand(0.0, 0.0)
    for _ in range(10):                      # one second
        cmd = turn_in_place(-body.theta, GAINS.k_theta, L, cmd.delta)
        for _ in range(100):
            body.advance(cmd.v, cmd.delta, 0.001)
    # Sampled and held: theta~ shrinks by (1 - k_theta T) per sample.
    assert body.theta == pytest.approx((1.0 - GAINS.k_theta * GAINS.period) ** 10, rel=1e-9)
    assert (body.x, body.y) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_turning_in_place_keeps_the_wheel_on_its_side():
    forward = turn_in_place(0.5, 1.0, L, delta_now=-1.5)
    backward = turn_in_place(0.5, 1.0, L, delta_now=1.5)
    assert forward.delta == pytest.approx(-0.5 * math.pi) and forward.v > 0
    assert backward.delta == pytest.approx(0.5 * math.pi) and backward.v < 0
    assert turn_in_place(0.0, 1.0, L, delta_now=0.3) == DriveCommand(0.0, 0.3)


@pytest.mark.parametrize('delta', [0.5 * math.pi - 0.5 * SIDE_BAND, -0.5 * math.pi + 0.01])
def test_near_pi_over_2_the_wheel_stays_on_its_side_and_v2_is_kept(delta):
    wanted = DriveCommand(0.8, delta)
    twin = keep_wheel_side(wanted, delta_now=-math.copysign(1.2, delta))
    assert twin.delta == pytest.approx(-math.copysign(0.5 * math.pi, delta))
    assert twin.v * math.sin(twin.delta) == pytest.approx(wanted.v * math.sin(wanted.delta))
    assert abs(twin.v * math.cos(twin.delta)) < 1e-12            # the small v1 is dropped
    assert keep_wheel_side(wanted, delta_now=math.copysign(0.3, delta)) == wanted


@pytest.mark.parametrize('wanted, delta_now', [(DriveCommand(0.8, 1.0), -1.2),   # v1 large
                                               (DriveCommand(-0.5, -1.5), 0.0)])  # straight
def test_elsewhere_the_laws_command_is_kept(wanted, delta_now):
    assert keep_wheel_side(wanted, delta_now) == wanted


def test_remark_1_as_printed_turns_at_k_v1_over_l_not_k_v1():
    # (57)-(58): v = k_v1 |theta~|, delta = -(pi/2) sgn theta~, i.e. k_theta = k_v1 / l.
    body = Body(PLANT, 0.0, 0.0, 0.2, slip=False)
    for _ in range(1000):
        cmd = turn_in_place(-body.theta, GAINS.k_v1 / L, L)
        assert cmd.v == pytest.approx(GAINS.k_v1 * abs(body.theta))
        body.advance(cmd.v, cmd.delta, 0.001)
    assert body.theta == pytest.approx(0.2 * math.exp(-GAINS.k_v1 / L), rel=1e-3)


def _time_to_arrive(phi_max: float, phi0: float) -> float:
    """Seconds until rho < 0.1 m from rho = 2 m, alpha = 0, phi = phi0, under the limits."""
    gains = dataclasses.replace(GAINS, phi_max=phi_max)
    body = Body(PLANT, *start_pose(2.0, 0.0, phi0, FORWARD), slip=False)
    cmd = DriveCommand(0.0, 0.0)
    for k in range(600):
        nav = navigation_variables(Pose2D(body.x, body.y, body.theta), Pose2D(0.0, 0.0, 0.0))
        if nav.rho < 0.1:
            return k * GAINS.period
        wanted = configuration_law(nav.rho, nav.alpha, nav.phi, FORWARD, gains, L, False)
        cmd = limit_command(wanted, cmd, LIMITS, GAINS.period)
        for _ in range(10):
            body.advance(cmd.v, cmd.delta, 0.01)
    return math.inf


@pytest.mark.parametrize('phi0', [1.5, 2.0, 2.5])
def test_phi_beyond_one_costs_the_printed_law_wide_swings_on_a_real_wheel(phi0):
    assert 1.5 * _time_to_arrive(GAINS.phi_max, phi0) < _time_to_arrive(math.inf, phi0)
