"""The plant of Section 2 with the values of Section 5.1."""
import dataclasses
import itertools
import math

import numpy as np
import pytest

from forklift_nav.sim.plant import (
    Actuators,
    Body,
    PlantParams,
    PoseNoise,
    stribeck_friction,
    Truck,
)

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


def test_the_viscous_term_of_92_93_opposes_the_motion_only_as_corrected():
    """(92) prints (... + f^c v/r_r) sgn(v): its viscous part is even in v, not odd."""
    def viscous_as_printed(v: float) -> float:      # the Stribeck term already even
        bracket = 1.2 - 1.0 * (1.0 - math.exp(-abs(v) / 0.1)) + 0.5 * v / 0.15
        return bracket * math.copysign(1.0, v)
    # m1 dv/dt = ... - r_r f_v: reversing (v < 0) needs f_v < 0. As printed, f_v > 0 there,
    # and the faster the truck reverses the harder it is pushed on.
    assert viscous_as_printed(-1.0) > 0.0
    assert viscous_as_printed(-2.0) > viscous_as_printed(-1.0)
    for v in (0.05, 0.5, 2.0):
        f = stribeck_friction(v, 1.2, 1.0, 0.1, 0.5 / 0.15)
        assert f > 0.0 and stribeck_friction(-v, 1.2, 1.0, 0.1, 0.5 / 0.15) == -f
        # Above the Stribeck speed: Coulomb plus the viscous 0.5 N s per rad/s of the wheel.
        if v >= 0.5:
            assert f == pytest.approx(0.2 + 1.0 * math.exp(-v / 0.1) + 0.5 * v / 0.15)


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


def test_bias_noise_is_one_offset_per_run_within_the_bounds_from_the_seed():
    truck = Truck(P, (1.0, 2.0, 0.5), noise_model='bias', seed=3)
    readings = np.array([truck.measure() for _ in range(50)])
    offset = readings[0] - (1.0, 2.0, 0.5)
    assert np.all(readings == readings[0])                      # constant over the run
    assert np.all(np.abs(offset) <= (P.noise_xy, P.noise_xy, P.noise_theta))
    assert np.allclose(offset, PoseNoise(P, 'bias', seed=3).bias, atol=1e-15)
    offsets = np.array([PoseNoise(P, 'bias', seed=s).bias for s in range(400)])
    assert np.all(np.abs(offsets) <= (P.noise_xy, P.noise_xy, P.noise_theta))
    assert np.all(offsets.max(axis=0) > 0.95 * np.array([P.noise_xy, P.noise_xy, P.noise_theta]))
    assert len({tuple(o) for o in offsets}) == 400              # a new offset for every seed


def test_a_batch_draws_its_own_bias_for_every_truck():
    n = 50
    batch = Truck(P, (np.zeros(n), np.zeros(n), np.zeros(n)), noise_model='bias', seed=1)
    first, again = np.array(batch.measure()), np.array(batch.measure())
    assert np.array_equal(first, again) and len(set(first[0])) == n
    per_sample = Truck(P, (np.zeros(n), np.zeros(n), np.zeros(n)), seed=1)
    assert not np.array_equal(per_sample.measure(), per_sample.measure())


def test_an_unknown_noise_model_is_refused_with_the_choices():
    with pytest.raises(ValueError, match=r"one of per-sample, bias, not 'white'"):
        Truck(P, (0.0, 0.0, 0.0), noise_model='white')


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


def test_the_wheel_odometry_reads_the_encoders_without_the_slip():
    """Read once per sample, as the simulations read it: the heading follows, the path not."""
    truck = Truck(P, (2.0, 1.0, 0.5), noise=False)
    odometry = truck.read_odometry()
    for k in range(32):                        # 4 s: 2 s straight, then 2 s on an arc
        for _ in range(12 + k % 2):
            truck.step(0.5, 0.0 if k < 16 else 0.4)
        odometry = truck.read_odometry()
        if k == 15:
            true = np.array(truck.pose) - (2.0, 1.0, 0.5)
            assert odometry[0] == pytest.approx(math.hypot(true[0], true[1]), rel=1e-3)
            assert odometry[1] == pytest.approx(0.0, abs=1e-6) and odometry[2] == 0.0
            straight = np.array(odometry)
    x, y, theta = odometry                     # in its own frame, from its own origin
    assert theta == pytest.approx(truck.pose[2] - 0.5, abs=0.005)   # the heading has no slip
    # On the arc the true O_b slips outwards by 0.1 rad; the odometry cannot see it.
    true = np.array(truck.pose[:2]) - (2.0, 1.0)
    c, s = math.cos(-0.5), math.sin(-0.5)
    true_in_odom = (c * true[0] - s * true[1], s * true[0] + c * true[1])
    assert math.hypot(x - true_in_odom[0], y - true_in_odom[1]) > 0.05
    assert math.hypot(x - straight[0], y - straight[1]) == pytest.approx(
        math.hypot(true_in_odom[0] - straight[0], true_in_odom[1] - straight[1]), rel=0.02)


def test_a_batch_keeps_the_trucks_it_selects_as_they_were():
    starts = (np.array([0.0, 1.0, 2.0]), np.array([0.0, -1.0, 2.0]), np.array([0.0, 2.0, -1.0]))
    batch = Truck(P, starts, noise_model='bias', seed=3)
    for _ in range(50):
        batch.step(np.array([1.0, -0.5, 0.2]), np.array([0.3, -1.2, 1.5]))
    before = [a.copy() for a in batch.pose]
    bias = [b.copy() for b in batch.pose_noise.bias]
    keep = np.array([True, False, True])
    batch.select(keep)
    assert batch.n == 2
    assert all(np.array_equal(a, b[keep]) for a, b in zip(batch.pose, before, strict=True))
    assert all(np.array_equal(a, b[keep]) for a, b in
               zip(batch.pose_noise.bias, bias, strict=True))
    batch.step(np.array([1.0, 0.2]), np.array([0.3, 1.5]))     # and steps on with two
    assert batch.measure()[0].shape == (2,)
