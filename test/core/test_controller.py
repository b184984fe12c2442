"""The controller's state machine: direction latch, Remark 2, final approach, reached, faults."""
import itertools
import math

from kinematic_loop import start_pose
import numpy as np
import pytest

from forklift_nav.core.control_laws import configuration_law, DriveCommand
from forklift_nav.core.controller import ConfigurationController, Mode
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.navigation import BACKWARD, FORWARD, navigation_variables
from forklift_nav.params.params_file import node_params
from forklift_nav.sim.scenario import run_scenario

PARAMS = node_params('configuration_controller')
GOAL = Pose2D(0.0, 0.0, 0.0)


def controller(**overrides) -> ConfigurationController:
    return ConfigurationController(ControllerConfig.from_params(PARAMS, **overrides))


def test_the_shipped_parameters_build_a_controller():
    config = ControllerConfig.from_params(PARAMS)
    assert config.robust and config.gains.k_v1 == 0.9 and config.gains.period == 0.125


@pytest.mark.parametrize('bad, words', [({'law': 'fuzzy'}, 'law must be'),
                                        ({'k_v2': 20.0}, '1/T'),
                                        ({'final_radius': 0.01}, 'final_radius'),
                                        ({'xy_tolerance': -1.0}, 'xy_tolerance')])
def test_bad_parameters_are_refused(bad, words):
    with pytest.raises(ValueError, match=words):
        ControllerConfig.from_params(PARAMS, **bad)


@pytest.mark.parametrize('start, direction', [((3.0, 0.0, 0.0), BACKWARD),
                                              ((-3.0, 0.0, 0.0), FORWARD),
                                              ((0.0, 3.0, 0.0), FORWARD)])
def test_the_direction_comes_from_the_goals_side(start, direction):
    c = controller()
    c.set_goal(GOAL)
    status = c.step(Pose2D(*start))
    assert status.direction == direction
    assert status.mode is (Mode.FORWARD if direction == FORWARD else Mode.BACKWARD)


def test_from_beside_the_goal_the_wheel_stays_across_and_the_truck_gets_going():
    """The goal at alpha - pi = -pi/2: v1 changes sign as the truck starts to turn.

    The law's wheel then swings from one end to the other, and O_b had not moved 5 cm after
    4 s; kept on its side (core.control_laws.keep_wheel_side) it has by 2.5 s.
    """
    start = (0.179, 2.477, 2.469)
    result = run_scenario(start, (-1.848, -0.260, 1.990), duration=4.0, seed=54, record=True)
    trace = result.trace
    moved = next((k for k, (x, y, _) in enumerate(trace.true_pose)
                  if math.hypot(x - start[0], y - start[1]) > 0.05), len(trace.t) - 1)
    assert trace.t[moved] < 2.5
    assert all(a * b >= 0.0 for a, b in itertools.pairwise(trace.delta_d[:moved]))


def test_noise_around_alpha_pi_over_2_does_not_flip_the_direction():
    """A per-sample direction rule (the peers') flips at every sample here; the latch never."""
    c = controller()
    c.set_goal(GOAL)
    c.step(start_pose(3.0, 0.3, 0.3, FORWARD))
    rng = np.random.default_rng(0)
    flips_per_tick_rule, last_region = 0, None
    for _ in range(200):
        alpha = 0.5 * math.pi + rng.uniform(-0.15, 0.15)
        pose = start_pose(3.0, alpha, 0.3, FORWARD)
        c.step(pose)
        region = abs(alpha) <= 0.5 * math.pi
        flips_per_tick_rule += last_region is not None and region != last_region
        last_region = region
    assert c.direction_flips == 0 and c.direction == FORWARD
    assert flips_per_tick_rule > 50


def test_the_direction_flips_once_the_goal_is_clearly_behind():
    c = controller()
    c.set_goal(GOAL)
    c.step(start_pose(3.0, 0.2, 0.0, FORWARD))
    # The laws steer by the fixes blended with the odometry (core.pose_filter): the jumped
    # fix is reached within a few samples, then direction_confirm samples flip it, once.
    directions = [c.step(start_pose(3.0, 0.5 * math.pi + 0.4, 0.0, FORWARD)).direction
                  for _ in range(20)]
    assert directions[:2] == [FORWARD] * 2           # direction_confirm = 3 samples past it
    assert directions[-1] == BACKWARD and c.direction_flips == 1


def test_remark_2_escape_from_the_alpha_pi_over_2_equilibrium():
    """The nominal law as printed (no phi saturation) has v1 = v2 = 0 there."""
    pose = start_pose(2.0, 0.5 * math.pi, 1.0, FORWARD)      # alpha' = 0, cos(alpha) = 0
    c = controller(phi_max=2.0, law='nominal')
    c.set_goal(GOAL)
    modes = [c.step(pose).mode for _ in range(5)]
    assert modes[:2] == [Mode.FORWARD, Mode.FORWARD] and Mode.ESCAPING in modes
    assert c.command.v > 0.0
    result = run_scenario(tuple(pose), tuple(GOAL), noise=False, slip=False, phi_max=2.0,
                          law='nominal')
    assert result.reached and result.final_xy_error < 0.02


def test_a_reached_goal_holds_still_with_a_zero_command():
    result = run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), duration=60.0, record=True)
    assert result.reached and result.time_to_reached < 30.0
    trace = result.trace
    after = [k for k, t in enumerate(trace.t) if t >= result.time_to_reached]
    assert all(trace.v_d[k] == 0.0 for k in after)
    settled = np.array([trace.true_pose[k] for k in after])
    assert np.ptp(settled, axis=0).max() < 1e-3               # no wander at the goal
    assert result.final_xy_error <= 0.02 and result.final_yaw_error <= 0.01


def test_the_goal_is_reached_only_after_the_settle_time():
    result = run_scenario((0.0, 0.0, 0.3), (0.0, 0.0, 0.0), duration=20.0, record=True)
    modes = result.trace.mode
    first_reached = modes.index('reached')
    settle = round(PARAMS['settle_time'] / PARAMS['period'])
    assert all(m == 'settling' for m in modes[first_reached - settle:first_reached])


def test_cancel_brake_and_restart_stop_under_control():
    c = controller()
    c.set_goal(GOAL)
    pose = Pose2D(-3.0, 0.0, 0.0)
    for _ in range(20):
        moving = c.step(pose)
    v = moving.command.v
    step = PARAMS['limits.fault_deceleration'] * PARAMS['period']
    assert v > step
    assert c.brake().v == pytest.approx(v - step)              # a category-1 stop, over T
    assert c.brake(0.04).v == pytest.approx(v - step - 0.04 * PARAMS['limits.fault_deceleration'])
    stopping = [c.brake() for _ in range(20)]
    assert stopping[-1].v == 0.0 and c.mode is Mode.FORWARD    # the phase stands meanwhile
    c.restart()
    assert c.mode is Mode.STARTING and c.step(pose).mode is Mode.FORWARD
    c.cancel()
    status = c.step(pose)
    assert status.mode is Mode.IDLE and 0.0 <= status.command.v < c.config.limits.a_max
    assert [c.step(pose).command.v for _ in range(5)][-1] == 0.0


def test_seeding_starts_the_limits_from_the_measured_state():
    c = controller()
    c.set_goal(GOAL)
    c.seed(DriveCommand(0.0, 0.8))                 # the wheel stands turned by hand
    first = c.step(Pose2D(-3.0, 0.0, 0.0)).command
    assert abs(first.delta - 0.8) <= PARAMS['limits.delta_rate_max'] * PARAMS['period'] + 1e-12


def test_a_reached_goal_stays_reached_through_a_fault_until_the_next_goal():
    c = controller()
    c.set_goal(GOAL)
    for _ in range(100):
        if c.step(Pose2D(0.001, 0.0, 0.0)).mode is Mode.REACHED:
            break
    assert c.mode is Mode.REACHED
    c.brake()
    c.brake(0.05)                                  # a second fault while stopped
    c.restart()
    moved = Pose2D(0.3, 0.1, 0.2)                  # e.g. a noisier pose after the fault
    statuses = [c.step(moved) for _ in range(20)]
    assert all(s.mode is Mode.REACHED and s.command.v == 0.0 for s in statuses)
    c.set_goal(Pose2D(-3.0, 0.0, 0.0))             # the next goal (behind) drives again
    c.brake()
    c.restart()
    assert c.step(Pose2D(0.0, 0.0, 0.0)).mode is Mode.BACKWARD


def test_a_new_goal_replaces_the_old_one():
    c = controller()
    c.set_goal(Pose2D(5.0, 0.0, 0.0))
    assert c.step(Pose2D(0.0, 0.0, 0.0)).direction == FORWARD
    c.set_goal(Pose2D(-5.0, 0.0, 0.0))
    assert c.step(Pose2D(0.0, 0.0, 0.0)).direction == BACKWARD


def test_remark_4_a_truck_pushed_off_the_goal_drives_again():
    c = controller()
    c.set_goal(GOAL)
    assert c.step(Pose2D(0.0, 0.0, 0.5)).mode is Mode.HOLDING     # rho = 0: final approach
    pushed = Pose2D(-2.0, 0.0, 0.5)
    modes = [c.step(pushed).mode for _ in range(10)]
    assert modes[-1] is Mode.FORWARD


@pytest.mark.parametrize('start', [(0.0, 0.0, 0.5 * math.pi), (0.3, 0.1, 3.0),
                                   (-0.2, 0.35, -1.5), (0.05, 0.0, 0.0)])
def test_the_final_approach_gets_within_the_tolerance(start):
    result = run_scenario(start, (0.0, 0.0, 0.0), duration=40.0)
    assert result.reached
    assert result.final_xy_error <= 0.02 and result.final_yaw_error <= 0.01


def test_a_drive_without_progress_falls_back_to_the_final_approach_moves():
    c = controller()
    c.set_goal(GOAL)
    blocked = Pose2D(-3.0, 1.0, 0.0)                 # the truck does not move
    timeout = round(PARAMS['progress_timeout'] / PARAMS['period'])
    modes = [c.step(blocked).mode for _ in range(timeout + 40)]
    assert modes[timeout - 2] is Mode.FORWARD
    assert Mode.HOLDING in modes[timeout:]
    assert Mode.ALIGNING in modes[timeout:]          # far away, yet no Remark-4 drive again


def test_a_tolerance_the_noise_cannot_support_is_refused_with_what_it_can():
    with pytest.raises(ValueError, match=r'xy_tolerance 0.001 m needs \d+ standing fixes .* '
                       r'supports xy_tolerance >= 0.004\d m'):
        controller(xy_tolerance=0.001)
    with pytest.raises(ValueError, match='supports yaw_tolerance >='):
        controller(yaw_tolerance=0.0001)
    controller(xy_tolerance=0.001, final_radius=0.0)  # the laws alone decide nothing by it


@pytest.mark.parametrize('seed', range(2))
@pytest.mark.parametrize('start', [(0.0, 0.0, 0.5 * math.pi), (0.3, 0.1, 3.0),
                                   (-0.2, 0.35, -1.5), (0.02, -0.01, 0.1)])
def test_a_5_mm_2_mrad_dock_ends_inside_and_no_move_leaves_it_further(start, seed):
    """(0, 0, pi/2) is the case that hunted for 20 s and ended 0.10 rad off."""
    result = run_scenario(start, (0.0, 0.0, 0.0), duration=40.0, seed=seed,
                          xy_tolerance=0.005, yaw_tolerance=0.002, record=True)
    assert result.reached and result.time_to_reached < 30.0
    assert result.final_xy_error <= 0.005 and result.final_yaw_error <= 0.002
    trace = result.trace
    error = [math.hypot(x, y) for x, y, _ in trace.true_pose]
    moves = [k for k in range(1, len(trace.mode)) if trace.mode[k] == 'approaching'
             and trace.mode[k - 1] != 'approaching']
    assert moves or math.hypot(*start[:2]) < 0.005
    for k in moves:                       # each move ends no further than it began (+ noise)
        end = next(j for j in range(k, len(trace.mode)) if trace.mode[j] != 'approaching')
        assert error[end] <= error[k] + 0.001, (trace.t[k], error[k], error[end])


@pytest.mark.parametrize('seed', range(2))
@pytest.mark.parametrize('lateral', [0.05, -0.1])
def test_beside_the_goal_point_a_leg_along_the_axis_makes_both_turns_short(seed, lateral):
    """No quarter turns: along the axis, face the point at a slant, drive, turn back."""
    result = run_scenario((0.0, lateral, 0.0), (0.0, 0.0, 0.0), duration=20.0, seed=seed,
                          record=True)
    assert result.reached and result.final_xy_error <= 0.02 and result.final_yaw_error <= 0.01
    trace = result.trace
    modes = [m for k, m in enumerate(trace.mode) if k == 0 or m != trace.mode[k - 1]]
    assert modes[:2] == ['holding', 'repositioning'], modes
    leg = [k for k, m in enumerate(trace.mode) if m == 'repositioning']
    assert all(trace.v_d[k] == 0.0 or trace.delta_d[k] == 0.0
               for k in leg)                      # straight (or steering, standing)
    assert max(abs(theta) for _, _, theta in trace.true_pose) < 0.4            # no quarter turn
    # The plan as a whole leaves the truck nearer: the approach after the leg ends nearer
    # to the goal than the leg began.
    error = [math.hypot(x, y) for x, y, _ in trace.true_pose]
    end = max(k for k, m in enumerate(trace.mode) if m == 'approaching')
    assert error[end + 1] < error[leg[0]]


@pytest.mark.parametrize('lateral, ready', [(0.05, 0.5 * math.pi), (0.0, 0.0)])
def test_a_standing_truck_sets_its_wheel_for_the_next_move_while_it_measures(lateral, ready):
    """Beside the goal's line the wheel goes across (a turn in place follows), on it straight."""
    c = controller()
    c.set_goal(GOAL)
    c.seed(DriveCommand(0.0, 0.5))                   # a stop left the wheel at 0.5 rad
    standing = Pose2D(3.0, 1.0, 0.2)                 # the odometry: O_b does not move
    statuses = [c.step(Pose2D(-0.25, lateral, 0.0), None, standing) for _ in range(12)]
    assert statuses[0].mode is Mode.HOLDING      # one fix so far: the move is not decided
    there = next(k for k, s in enumerate(statuses) if s.command.delta == pytest.approx(ready))
    deltas = [0.5] + [s.command.delta for s in statuses[:there + 1]]
    assert all(abs(b - ready) < abs(a - ready) for a, b in itertools.pairwise(deltas))
    assert all(s.command.v == 0.0 for s in statuses[:there + 1])    # it swings, standing


@pytest.mark.parametrize('final_radius, same', [(0.0, True), (0.3, False)])
def test_only_our_laws_steer_by_the_wheels_the_papers_take_the_raw_fix(final_radius, same):
    """final_radius 0 is the paper's controller: the odometry changes nothing there."""
    wheels, blind = controller(final_radius=final_radius), controller(final_radius=final_radius)
    for c in (wheels, blind):
        c.set_goal(GOAL)
    rng = np.random.default_rng(2)
    for k in range(12):
        fix = Pose2D(-3.0 + 0.1 * k + rng.uniform(-0.01, 0.01), 0.2, 0.1)
        odometry = Pose2D(0.13 * k, 0.02 * k, 0.01 * k)      # wheels that disagree a little
        a, b = wheels.step(fix, None, odometry).command, blind.step(fix, None, None).command
    assert (a == b) is same


def test_the_laws_drive_no_faster_than_the_truck_stops_at_the_goal():
    c = controller()
    c.set_goal(GOAL)
    pose, standing = start_pose(0.4, 0.8, 0.3, FORWARD), Pose2D(0.0, 0.0, 0.0)
    wanted = configuration_law(*navigation_variables(pose, GOAL)[:3], FORWARD,
                               c.config.gains, c.config.wheelbase)
    limits, period = c.config.limits, c.config.gains.period
    stop_within = limits.a_max * (math.sqrt(period ** 2 + 0.8 / limits.a_max) - period)
    assert abs(wanted.v) > stop_within + 0.1         # the law alone would go faster
    statuses = [c.step(pose, None, standing) for _ in range(30)]
    assert all(s.mode is Mode.FORWARD for s in statuses)
    assert abs(statuses[-1].command.v) == pytest.approx(stop_within)


@pytest.mark.parametrize('seed', range(3))
def test_near_the_goals_axis_the_one_turn_in_place_is_to_the_goal_heading(seed):
    """0.25 m behind the goal, 3 mm off its axis and 0.08 rad off its heading: turn, drive."""
    result = run_scenario((-0.25, 0.003, 0.08), (0.0, 0.0, 0.0), duration=20.0, seed=seed,
                          record=True)
    assert result.reached and result.final_xy_error <= 0.02 and result.final_yaw_error <= 0.01
    modes = [m for k, m in enumerate(result.trace.mode)
             if k == 0 or m != result.trace.mode[k - 1]]
    turns = [m for m in modes if m in ('aligning', 'turning in place')]
    assert turns == ['aligning'], modes


@pytest.mark.parametrize('start', [(1.0, 0.0, 0.0), (-1.8, 0.0, 0.0)])
def test_a_goal_on_the_trucks_line_is_docked_by_one_straight_drive(start):
    """No laws curving off the line and back, no turn in place: the final approach drives it."""
    result = run_scenario(start, (0.0, 0.0, 0.0), duration=20.0, record=True)
    assert result.reached and result.final_xy_error <= 0.02 and result.final_yaw_error <= 0.01
    assert set(result.trace.mode) <= {'holding', 'approaching', 'settling', 'reached'}
    assert result.direction_switches == 0 and result.time_to_reached < 4.5


@pytest.mark.parametrize('start', [(1.0, 0.05, 0.0), (1.0, 0.0, 0.05), (2.5, 0.0, 0.0)])
def test_off_the_line_or_beyond_its_reach_the_laws_drive(start):
    result = run_scenario(start, (0.0, 0.0, 0.0), duration=30.0, record=True)
    assert result.trace.mode[0] == 'backward' and result.reached


def test_the_fixes_of_the_drive_count_so_the_stand_after_it_is_short():
    """Fused while approaching, carried by the odometry: one look after the drive decides."""
    result = run_scenario((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), duration=10.0, record=True)
    modes = result.trace.mode
    arrived = modes.index('approaching') + modes[modes.index('approaching'):].index('holding')
    stand = modes[arrived:].index('settling')
    assert stand <= PARAMS['hold_samples'] and result.time_to_reached <= 3.0
