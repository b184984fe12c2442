"""The plant of Section 2 with the values of Section 5.1."""
import dataclasses
import itertools
import math

import numpy as np
import pytest

from forklift_nav.sim.plant import Actuators, Body, PlantParams, stribeck_friction, Truck

P = PlantParams.from_config()


def step_response(params: PlantParams, v_d: float, delta_d: float, steps: int = 100,
                  delta0: float = 0.0) -> tuple[list[float], list[float]]:
    act = Actuators(params)
    act.delta = act._delta_prev = delta0
    vs, deltas = [], []
    for _ in range(steps):
        act.step(v_d, delta_d)
        vs.append(act.v)
        deltas.append(act.delta)
    return vs, deltas


def test_the_papers_drive_gain_barely_damps_when_sampled_at_100_hz():
    paper = dataclasses.replace(P, kp_v=400.0, voltage_max=1e9)
    vs, _ = step_response(paper, 1.0, 0.0, steps=30)
    errors = [v - 1.0 for v in vs[20:]]
    assert all(a * b < 0 for a, b in itertools.pairwise(errors))   # alternates
    assert min(abs(e) for e in errors) > 0.3                                    # after 0.2 s
    ours, _ = step_response(P, 1.0, 0.0, steps=30)
    assert abs(ours[-1] - ours[-2]) < 1e-3


@pytest.mark.parametrize('delta', [0.0, 0.8, 0.5 * math.pi])
def test_the_scheduled_drive_loop_tracks_with_the_error_of_28(delta):
    vs, _ = step_response(P, 0.5, delta, steps=100, delta0=delta)
    k_emf = P.motor_emf_constant / P.emf_radius
    assert vs[-1] == pytest.approx(0.5 * P.kp_v / (P.kp_v + k_emf / (
        _m1(delta) / _m1(0.0))), rel=0.02)
    assert max(vs) < 0.5 * 1.05                  # no more than 5 % overshoot


def _m1(delta: float) -> float:
    inertia_front = P.inertia_front / P.front_wheel_radius ** 2
    return P.wheel_radius * ((P.mass + inertia_front) * math.cos(delta) ** 2
                             + P.inertia_body / P.wheelbase ** 2 * math.sin(delta) ** 2
                             + P.inertia_rear)


def test_the_steering_is_overdamped_as_31_asks():
    _, deltas = step_response(P, 0.0, 1.0, steps=60)
    assert max(deltas) < 1.0 + 1e-3
    assert deltas[-1] == pytest.approx(1.0, abs=1e-3)
    # monotone up to the micro-radian chatter of Coulomb friction at rest
    assert all(b >= a - 1e-4 for a, b in itertools.pairwise(deltas))


def test_the_steering_stops_at_its_mechanical_limit():
    _, deltas = step_response(P, 0.0, 3.0, steps=100)
    assert deltas[-1] == pytest.approx(P.steer_stop)


def test_stribeck_friction_is_odd_and_dips_between_static_and_coulomb():
    rates = np.linspace(-2, 2, 81)
    f = stribeck_friction(rates, 1.2, 1.0, 0.1, 0.5, np)
    assert np.allclose(f, -f[::-1])
    assert stribeck_friction(0.0, 1.2, 1.0, 0.1, 0.5) == 0.0
    assert stribeck_friction(1e-6, 1.2, 1.0, 0.1, 0.5) == pytest.approx(1.2, abs=1e-4)
    assert stribeck_friction(0.5, 1.2, 1.0, 0.1, 0.0) == pytest.approx(0.2 + math.exp(-5))


def test_kinematics_16_18_drive_an_arc_of_radius_l_over_tan_delta():
    body = Body(P, 0.0, 0.0, 0.0, slip=False)
    delta = -0.4                        # rear wheel to the right turns the truck left
    v = 1.0
    for _ in range(1000):
        body.advance(v, delta, 0.001)
    rate = -(v / P.wheelbase) * math.sin(delta)
    assert body.theta == pytest.approx(rate, rel=1e-9)
    radius = v * math.cos(delta) / rate
    assert (body.x, body.y) == pytest.approx(
        (radius * math.sin(rate), radius * (1 - math.cos(rate))), abs=1e-6)


def test_slip_turns_the_velocity_of_o_b_against_the_turn():
    plain, slipping = Body(P, 0.0, 0.0, 0.0, slip=False), Body(P, 0.0, 0.0, 0.0, slip=True)
    for body in (plain, slipping):
        body.advance(1.0, -0.3, 0.01)        # turning left: dtheta/dt > 0
    direction = math.atan2(slipping.y, slipping.x) - math.atan2(plain.y, plain.x)
    assert direction == pytest.approx(-P.slip_angle, abs=1e-3)


def test_measurement_noise_is_bounded_uniform_and_seeded():
    truck = Truck(P, (1.0, 2.0, 0.5), seed=3)
    readings = np.array([truck.measure() for _ in range(5000)])
    err = readings - (1.0, 2.0, 0.5)
    assert np.all(np.abs(err[:, :2]) <= P.noise_xy) and np.all(np.abs(err[:, 2]) <= P.noise_theta)
    assert np.abs(err[:, 0]).max() > 0.95 * P.noise_xy
    again = Truck(P, (1.0, 2.0, 0.5), seed=3)
    assert np.allclose([again.measure() for _ in range(5000)], readings)


def test_a_batch_steps_exactly_like_single_trucks():
    starts = [(0.0, 0.0, 0.0), (1.0, -1.0, 2.0), (3.0, 2.0, -1.0)]
    commands = [(1.0, 0.3), (-0.5, -1.2), (0.2, 1.5)]
    singles = [Truck(P, s, noise=False) for s in starts]
    batch = Truck(P, tuple(np.array(c) for c in zip(*starts, strict=True)), noise=False)
    v_d = np.array([c[0] for c in commands])
    delta_d = np.array([c[1] for c in commands])
    for _ in range(300):
        for truck, (v, d) in zip(singles, commands, strict=True):
            truck.step(v, d)
        batch.step(v_d, delta_d)
    for k, truck in enumerate(singles):
        assert np.allclose([a[k] for a in batch.pose], truck.pose, atol=1e-12)
