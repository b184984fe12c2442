"""The supervisor's rules with the shipped parameters, without DDS.

Goals in another frame, with NaN or inf, with a quaternion that is no rotation about z, or
outside the workspace are refused and counted, and leave the truck as it was; an empty frame
cancels. A stale pose, stale feedback, a fix that disagrees with the wheels, a frozen fix or
fixes at the wrong rate stop the truck under control; it drives on once the fixes have agreed
with the wheels for `pose_check.recovery_time`, from the measured speed and steering.
"""
from __future__ import annotations

import itertools
import math

import pytest

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.drive_joints import DriveState
from forklift_nav.core.geometry import yaw_to_quaternion
from forklift_nav.core.pose_check import WINDOW_LIMIT
from forklift_nav.core.supervisor import CHECK_PERIOD, Supervisor, SupervisorConfig
from forklift_nav.params.params_file import node_params

PARAMS = node_params('configuration_controller')
T = PARAMS['period']
TIMEOUT = PARAMS['pose_timeout']
R = PARAMS['truck.wheel_radius']
STOP_STEP = PARAMS['limits.fault_deceleration'] * T       # what a fault stop takes off per T
RECOVERY = PARAMS['pose_check.recovery_time']

START = -3.0                                    # the truck drives from (START, 0) to the origin


def with_goal(x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> Supervisor:
    """A supervisor of the shipped parameters with an accepted goal."""
    supervisor = Supervisor.from_params(PARAMS)
    assert supervisor.on_goal('map', (x, y, 0.0), yaw_to_quaternion(theta))[0]
    return supervisor


def feedback(supervisor: Supervisor, wheel_x: float, now: float, v: float | None = None,
             delta: float = 0.0) -> None:
    """The wheels of a truck whose O_b is at (wheel_x, 0) heading +x, at `now`.

    They turn at speed v, by default the commanded speed: a drive that follows.
    """
    v = supervisor.controller.command.v if v is None else v
    supervisor.on_feedback(DriveState(v, delta, 0.0, (wheel_x - START) / R), round(now * 1e9),
                           now)


def pose(supervisor: Supervisor, x: float, now: float, frame: str = 'map',
         y: float = 0.0, quaternion: tuple[float, ...] = yaw_to_quaternion(0.0),
         wheel_x: float | None = None) -> DriveCommand | None:
    """Feed the wheels and one pose facing +x, both stamped `now`; the supervisor's answer.

    The wheels are at `wheel_x`, by default where the pose is.
    """
    feedback(supervisor, x if wheel_x is None else wheel_x, now)
    return supervisor.on_pose(frame, x, y, quaternion, now, round(now * 1e9))


def drive(supervisor: Supervisor, samples: int, t0: float = 0.0) -> list[DriveCommand]:
    """Poses at 10 Hz, moving 1 cm per sample from START; the commands answering them."""
    return [pose(supervisor, START + 0.01 * k, t0 + T * k) for k in range(samples)]


def stand(supervisor: Supervisor, x: float, t0: float, seconds: float,
          wheel_x: float | None = None) -> list[DriveCommand]:
    """Poses at x, 10 Hz, for `seconds` from t0 (the wheels at `wheel_x`)."""
    return [pose(supervisor, x, t0 + T * k, wheel_x=wheel_x)
            for k in range(round(seconds / T))]


def stops_under_control(before: float, commands: list[DriveCommand]) -> bool:
    """Speeds falling from `before` to zero, by no more than `fault_deceleration` per T."""
    speeds = [before] + [c.v for c in commands]
    return speeds[-1] == 0.0 and all(
        0.0 <= a - b <= STOP_STEP + 1e-12 for a, b in itertools.pairwise(speeds))


# --- goals -------------------------------------------------------------------------------

def test_an_accepted_goal_is_driven_to() -> None:
    supervisor = Supervisor.from_params(PARAMS)
    accepted, why = supervisor.on_goal('map', (1.0, 2.0, 0.0), yaw_to_quaternion(0.5))
    assert accepted and why == 'goal (1.000, 2.000, 0.500) accepted'
    report = supervisor.report()
    assert report.goal == pytest.approx((1.0, 2.0, 0.5)) and report.mode == 'starting'
    assert (supervisor.goals_accepted, supervisor.goals_refused) == (1, 0)
    supervisor = with_goal()
    commands = drive(supervisor, 10)
    assert commands[0].v > 0.0
    assert all(b.v > a.v for a, b in itertools.pairwise(commands))   # speeding up towards it
    assert supervisor.report().distance_error == pytest.approx(-START - 0.09)
    assert supervisor.report().fault == ''


@pytest.mark.parametrize('frame, position, quaternion, words', [
    ('odom', (1.0, 0.0, 0.0), yaw_to_quaternion(0.0), "frame 'odom' is not 'map'"),
    ('map', (math.nan, 0.0, 0.0), yaw_to_quaternion(0.0), 'not a finite number'),
    ('map', (1.0, math.inf, 0.0), yaw_to_quaternion(0.0), 'not a finite number'),
    ('map', (1.0, 0.0, 0.0), (0.0, 0.0, math.nan, 1.0), 'not a finite number'),
    ('map', (1.0, 0.0, 0.0), (0.0, 0.0, 0.5, 0.5), 'not a unit rotation about z'),
    ('map', (1.0, 0.0, 0.0), (0.7071068, 0.0, 0.0, 0.7071068), 'not a unit rotation about z'),
    ('map', (50.01, 0.0, 0.0), yaw_to_quaternion(0.0), 'outside the workspace'),
    ('map', (0.0, -50.01, 0.0), yaw_to_quaternion(0.0), 'outside the workspace'),
])
def test_a_refused_goal_is_counted_and_leaves_the_truck_as_it_was(
        frame: str, position: tuple[float, float, float], quaternion: tuple[float, ...],
        words: str) -> None:
    supervisor, untouched = with_goal(), with_goal()
    before = drive(supervisor, 5)
    assert before == drive(untouched, 5)
    accepted, why = supervisor.on_goal(frame, position, quaternion)
    assert not accepted and words in why
    assert supervisor.last_refusal == why
    assert (supervisor.goals_accepted, supervisor.goals_refused) == (1, 1)
    assert supervisor.report().goal == untouched.report().goal
    assert drive(supervisor, 5, t0=0.5) == drive(untouched, 5, t0=0.5)


def test_the_workspace_bounds_are_inside_it() -> None:
    supervisor = Supervisor.from_params(PARAMS)
    for x, y in ((50.0, -50.0), (-50.0, 50.0)):
        assert supervisor.on_goal('map', (x, y, 0.0), yaw_to_quaternion(0.0))[0]
    assert supervisor.goals_refused == 0


def test_a_pallet_entry_whose_staging_pose_is_outside_the_workspace_is_refused() -> None:
    supervisor = Supervisor.from_params({**PARAMS, 'entry_length': 1.2})
    facing_out = supervisor.on_goal('map', (-49.5, 0.0, 0.0), yaw_to_quaternion(0.0))
    assert not facing_out[0] and 'staging pose (-50.700, 0.000)' in facing_out[1]
    assert supervisor.on_goal('map', (-49.5, 0.0, 0.0), yaw_to_quaternion(math.pi))[0]


def test_an_empty_frame_cancels_the_goal_and_stops_the_truck() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 5)[-1]
    assert last.v > 0.0
    assert supervisor.on_goal('', (9.0, 9.0, 0.0), yaw_to_quaternion(0.0)) == (
        True, 'cancelled (empty frame_id)')
    assert stops_under_control(last.v, stand(supervisor, START + 0.05, 5 * T, 1.0))
    report = supervisor.report()
    assert report.goal is None and report.mode == 'idle'
    assert (supervisor.goals_accepted, supervisor.goals_refused) == (1, 0)


def test_cancel_stops_the_truck_under_control_and_forgets_the_goal() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 8)[-1]
    assert last.v > 0.0
    supervisor.cancel()
    assert pose(supervisor, START + 0.08, 8 * T) == DriveCommand(
        max(last.v - STOP_STEP, 0.0), last.delta)
    assert supervisor.report().goal is None and supervisor.report().mode == 'idle'
    ticks = [supervisor.on_tick(8 * T + 2 * TIMEOUT + T * k) for k in range(10)]
    assert stops_under_control(last.v - STOP_STEP, ticks)         # poses stopping still count


# --- stale poses and feedback --------------------------------------------------------------

def test_with_nothing_heard_and_nothing_to_do_there_is_no_fault() -> None:
    supervisor = Supervisor.from_params(PARAMS)
    assert supervisor.on_tick(100.0) is None and supervisor.fault == ''
    assert supervisor.on_goal('map', (1.0, 0.0, 0.0), yaw_to_quaternion(0.0))[0]
    # A goal just before the first pose and feedback (a graph that starts): they have their
    # timeouts from the first check that needs them; the truck stands meanwhile.
    assert supervisor.on_tick(100.0) is None and supervisor.fault == ''
    assert supervisor.on_tick(100.0 + PARAMS['feedback_timeout'] - 0.01) is None
    assert supervisor.on_tick(100.0 + TIMEOUT + 0.01) == DriveCommand(0.0, 0.0)
    assert supervisor.fault.startswith('stale pose')
    assert set(supervisor.faults) == {'stale pose', 'stale feedback'}


def test_a_stale_pose_stops_the_truck_until_fresh_poses_agree_a_while() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 8)[-1]
    t = 7 * T
    assert last.v > 0.0
    feedback(supervisor, START + 0.07, t + TIMEOUT)                  # the wheels still talk
    assert supervisor.on_tick(t + TIMEOUT - 0.01) is None          # not yet
    stop = supervisor.on_tick(t + TIMEOUT + 0.01)
    assert stop == DriveCommand(max(last.v - STOP_STEP, 0.0), last.delta)   # wheel held
    assert supervisor.fault.startswith('stale pose')
    assert supervisor.report().mode == 'stopped by fault'
    feedback(supervisor, START + 0.07, t + 0.6)
    ticks = [supervisor.on_tick(t + 0.4 + T * k) for k in range(10)]   # and at every tick
    assert stops_under_control(stop.v, ticks)
    fresh = stand(supervisor, START + 0.07, t + 1.5, RECOVERY + 2 * T)
    assert [c.v for c in fresh[:-2]] == [0.0] * (len(fresh) - 2)    # agreeing, not trusted yet
    assert supervisor.fault == '' and fresh[-1].v > 0.0
    assert supervisor.report().mode != 'stopped by fault'


def test_stale_feedback_stops_the_truck_and_it_starts_again_from_the_measured_speed() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 12)[-1]
    x, t = START + 0.11, 11 * T
    assert last.v > 0.5
    blind = [supervisor.on_pose('map', x, 0.0, yaw_to_quaternion(0.0), t + T * k,
                                round((t + T * k) * 1e9)) for k in range(1, 15)]
    assert 'stale feedback' in supervisor.faults
    assert blind[1].v > 0.0 and blind[-1].v == 0.0                # stale after 0.3 s: stop
    assert stops_under_control(blind[2].v, blind[3:])
    t += 15 * T
    back = stand(supervisor, x, t, RECOVERY + 3 * T)             # the truck stands: v = 0
    first = next(c.v for c in back if c.v > 0.0)
    assert supervisor.fault == '' and first <= PARAMS['limits.a_max'] * T + 1e-12


def test_a_short_stall_of_the_node_is_not_the_inputs_silence() -> None:
    """0.2 s without a callback: what came meanwhile waits; the timeouts do not count it."""
    supervisor = with_goal()
    drive(supervisor, 8)
    t = 7 * T                                       # the last pose and feedback
    supervisor.on_tick(t + CHECK_PERIOD)
    resumed = t + CHECK_PERIOD + 0.2
    supervisor.on_stall(0.2)
    # 0.3 s since the last feedback, 0.2 s of it heard (feedback_timeout 0.25 s)
    assert supervisor.on_tick(resumed) is None and supervisor.fault == ''
    assert supervisor.on_tick(resumed + 0.04) is None
    assert supervisor.on_tick(resumed + 0.06) is not None    # a real silence is still found
    assert supervisor.fault.startswith('stale feedback')


def test_a_stall_longer_than_a_timeout_is_its_own_fault_until_the_fixes_agree() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 8)[-1]
    t = 7 * T
    supervisor.on_stall(0.35)
    assert supervisor.fault.startswith('controller stall: the node did not run for 0.35 s')
    stop = supervisor.on_tick(t + 0.35)                     # the queues not read yet
    assert stop == DriveCommand(max(last.v - STOP_STEP, 0.0), last.delta)
    assert list(supervisor.faults) == ['controller stall']     # no input is blamed
    x = START + 0.07 + last.v * 0.35
    back = stand(supervisor, x, t + 0.35, RECOVERY + 2 * T)
    assert supervisor.fault == '' and back[-1].v > 0.0
    assert all(c.v < last.v for c in back)


def test_a_fault_stop_follows_a_truck_already_slower_than_its_ramp() -> None:
    """The bridge braked during a stall: the stop goes down to the wheels, never up to them."""
    supervisor = with_goal()
    last = drive(supervisor, 8)[-1]
    t = 7 * T
    assert last.v > 0.5
    supervisor.on_stall(0.4)
    feedback(supervisor, START + 0.08, t + 0.4, v=0.1)       # what waited: the braked wheel
    stop = supervisor.on_tick(t + 0.4)
    assert stop == DriveCommand(0.1, last.delta)             # not last.v - STOP_STEP
    feedback(supervisor, START + 0.09, t + 0.44, v=0.12)     # a wheel that rolls on a little
    assert supervisor.on_tick(t + 0.44).v == pytest.approx(     # then its ramp from there
        0.1 - PARAMS['limits.fault_deceleration'] * 0.04)


def test_a_stall_without_a_goal_is_no_fault() -> None:
    supervisor = Supervisor.from_params(PARAMS)
    feedback(supervisor, START, 0.0)
    supervisor.on_stall(1.0)
    assert supervisor.fault == '' and supervisor.on_tick(1.0) is None


def test_a_reached_goal_holds_zero_through_faults_until_the_next_goal() -> None:
    supervisor = with_goal(START)                   # the truck stands on its goal
    t = 0.0
    while supervisor.report().mode != 'reached':
        assert t < 10.0, 'the goal under the truck is never reached'
        pose(supervisor, START, t)
        t += T
    assert supervisor.on_tick(t + TIMEOUT + 0.01).v == 0.0         # a stale pose: a fault
    assert supervisor.fault.startswith('stale pose')
    t += TIMEOUT + T
    moved = START + 0.3                               # pushed 0.3 m, the wheels saw it
    commands = stand(supervisor, moved, t, RECOVERY + 1.0)
    assert supervisor.fault == '' and supervisor.report().mode == 'reached'
    assert all(c.v == 0.0 for c in commands)          # 0.3 m off its goal: still zero
    assert supervisor.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))[0]
    assert pose(supervisor, moved, t + RECOVERY + 1.0).v != 0.0   # the next goal


@pytest.mark.parametrize('frame, x, y, quaternion', [
    ('odom', START, 0.0, yaw_to_quaternion(0.0)),
    ('map', math.nan, 0.0, yaw_to_quaternion(0.0)),
    ('map', START, math.inf, yaw_to_quaternion(0.0)),
    ('map', START, 0.0, (0.0, 0.0, 0.6, 0.6)),
])
def test_a_refused_pose_is_counted_and_does_not_keep_the_truck_alive(
        frame: str, x: float, y: float, quaternion: tuple[float, ...]) -> None:
    supervisor = with_goal()
    drive(supervisor, 3)
    for k in range(3, 10):
        assert supervisor.on_pose(frame, x, y, quaternion, T * k) is None
    assert supervisor.poses_refused == 7
    assert supervisor.on_tick(9 * T).v < 0.5 and supervisor.fault.startswith('stale pose')


def test_a_new_goal_does_not_clear_a_fault() -> None:
    supervisor = with_goal()
    drive(supervisor, 5)
    supervisor.on_tick(1.0)
    assert supervisor.on_goal('map', (2.0, 0.0, 0.0), yaw_to_quaternion(0.0))[0]
    assert supervisor.report().mode == 'stopped by fault'
    assert supervisor.on_tick(1.1).v < 0.5
    after = stand(supervisor, START + 0.04, 1.2, RECOVERY + 2 * T)   # agreeing poses clear it
    assert after[2].v == 0.0 and after[-1].v > 0.0
    assert supervisor.report().goal == pytest.approx((2.0, 0.0, 0.0))


# --- fixes against the wheels ------------------------------------------------------------

def test_a_fix_off_the_wheels_stops_the_truck_until_it_agrees_again() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 10)[-1]
    x, t = START + 0.09, 10 * T
    off = stand(supervisor, x + 1.0, t, 5.0, wheel_x=x)          # a wrong reflector layer
    assert supervisor.fault.startswith('pose disagrees with the wheels: 1.000 m')
    assert stops_under_control(last.v, off)                       # never taken, however long
    assert supervisor.report().mode == 'stopped by fault'
    back = stand(supervisor, x, t + 5.0, RECOVERY + 2 * T)       # the offset has gone
    assert back[0].v == 0.0 and back[-1].v > 0.0 and supervisor.fault == ''


def test_a_persistent_offset_at_the_goal_never_ends_in_reached() -> None:
    supervisor = with_goal(START)
    t = 0.0
    stand(supervisor, START, t, 0.5)
    stand(supervisor, START + 0.5, 0.5, 20.0, wheel_x=START)    # 0.5 m: beyond the margin
    assert supervisor.report().mode == 'stopped by fault'
    assert supervisor.fault.startswith('pose disagrees')


def test_fixes_within_the_noise_drive_and_an_offset_that_adds_up_stops() -> None:
    supervisor = with_goal()
    drive(supervisor, 5)
    x, t = START + 0.04, 5 * T
    noise = PARAMS['pose_noise.sigma_xy']

    def still(offset: float, now: float) -> DriveCommand | None:
        """A fix `offset` off a truck whose wheels stand at x."""
        feedback(supervisor, x, now, v=0.0)
        return supervisor.on_pose('map', x + offset, 0.0, yaw_to_quaternion(0.0), now,
                                  round(now * 1e9))

    for k in range(16):                       # noise of +-2 sigma while the truck stands
        assert still((-1) ** k * 2.0 * noise, t + k * T) is not None
    assert supervisor.fault == ''
    # 4 sigma again and again: no fix alone is past the limit, four together are.
    t += 16 * T
    statistics = []
    for k in range(4):
        still(4.0 * noise, t + k * T)
        statistics.append(supervisor.pose_check.statistic)
    assert supervisor.fault.startswith('pose disagrees'), supervisor.fault
    assert '(the mean of the last 4 fixes' in supervisor.fault
    assert statistics[0] < WINDOW_LIMIT < statistics[-1]


def test_a_frozen_fix_stops_the_truck_when_the_wheels_move() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 10)[-1]
    x, t = START + 0.09, 10 * T
    assert pose(supervisor, x, t + T, wheel_x=x).v > 0.0           # standing: a repeat is fine
    frozen = pose(supervisor, x, t + 2 * T, wheel_x=x + 0.01)      # the wheels rolled 1 cm
    assert supervisor.fault.startswith('pose frozen') and frozen.v < last.v + 0.11


@pytest.mark.parametrize('rate, fault', [(100.0, True), (25.0, True), (10.0, False),
                                         (1.0 / T, False), (1.0 / (2.2 * T), True)])
def test_fixes_at_a_rate_outside_half_to_twice_the_period_stop_the_truck(
        rate: float, fault: bool) -> None:
    supervisor = with_goal()
    dt = 1.0 / rate
    for k in range(8):
        pose(supervisor, START, k * dt)
    assert supervisor.fault.startswith('pose rate') == fault, supervisor.fault


def test_accept_pose_takes_the_next_fix_as_the_truth() -> None:
    supervisor = with_goal()
    drive(supervisor, 5)
    stand(supervisor, START + 1.0, 5 * T, 1.0, wheel_x=START + 0.04)
    assert supervisor.fault.startswith('pose disagrees')
    supervisor.accept_pose()
    after = 5 * T + 1.0                     # the next fix after standing
    assert pose(supervisor, START + 1.0, after, wheel_x=START + 0.04).v is not None
    assert supervisor.fault == '' and pose(supervisor, START + 1.0, after + T,
                                           wheel_x=START + 0.04).v >= 0.0


def test_a_new_goal_starts_from_the_measured_steering() -> None:
    supervisor = Supervisor.from_params(PARAMS)
    feedback(supervisor, START, 0.0, delta=0.7)                    # the wheel stands turned
    assert supervisor.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))[0]
    supervisor.on_pose('map', START, 0.0, yaw_to_quaternion(0.0), 0.05, 50_000_000)
    first = supervisor.report().command
    assert abs(first.delta - 0.7) <= PARAMS['limits.delta_rate_max'] * T + 1e-12


# --- parameters --------------------------------------------------------------------------

@pytest.mark.parametrize('name, value, words', [
    ('pose_timeout', 0.0, 'must be > 0'),
    ('feedback_timeout', -0.1, 'must be > 0'),
    ('workspace.x_max', -50.0, 'workspace bounds are empty'),
    ('workspace.y_min', 60.0, 'workspace bounds are empty'),
])
def test_bad_check_parameters_are_refused(name: str, value: float, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        SupervisorConfig.from_params({**PARAMS, name: value})


# --- the limits over the real time between poses -------------------------------------------

LIMITS = {name: PARAMS[f'limits.{name}'] for name in ('a_max', 'delta_rate_max')}


def steps(commands: list[DriveCommand]) -> tuple[float, float]:
    """The largest change of v and of delta between two commands."""
    return (max(abs(b.v - a.v) for a, b in itertools.pairwise(commands)),
            max(abs(b.delta - a.delta) for a, b in itertools.pairwise(commands)))


@pytest.mark.parametrize('rate', [100.0, 25.0, 10.0, 8.0])
@pytest.mark.parametrize('stamped', [True, False])
def test_the_limits_hold_in_real_time_whatever_the_pose_rate(rate: float, stamped: bool) -> None:
    """In the band the truck ramps at the limits; outside it, the stop keeps to them too."""
    supervisor = with_goal(0.0, 2.0, 1.5)          # 3.6 m away and to the side: v and delta ramp
    dt = 1.0 / rate
    commands = []
    for k in range(round(3.0 * rate)):              # 3 s, the truck held at its start
        t = k * dt
        feedback(supervisor, START, t)
        commands.append(supervisor.on_pose('map', START, 0.0, yaw_to_quaternion(0.0), t,
                                           round(t * 1e9) if stamped else None))
    dv, ddelta = steps(commands)
    interval = min(dt, T)                            # never more than one period T
    assert dv <= max(LIMITS['a_max'], PARAMS['limits.fault_deceleration']) * interval + 1e-12
    assert ddelta <= LIMITS['delta_rate_max'] * interval + 1e-12
    if 0.5 * T <= dt <= 2 * T:
        assert dv > 0.9 * LIMITS['a_max'] * interval     # and it does ramp at the limit
        assert max(abs(c.v) for c in commands) > 0.5
    else:
        assert supervisor.fault.startswith('pose rate') and commands[-1].v == 0.0


def test_the_stamps_count_not_the_arrival_times() -> None:
    """Poses that arrive in a burst were still measured T apart: full steps, as offline."""
    supervisor = with_goal(0.0, 2.0, 1.5)
    commands = []
    for k in range(20):                  # each with the wheels at its stamp, as the node gets
        now, stamp = 1.0 + 1e-4 * k, round(k * T * 1e9)
        supervisor.on_feedback(DriveState(supervisor.controller.command.v, 0.0, 0.0, 0.0),
                               stamp, now)
        commands.append(supervisor.on_pose('map', START, 0.0, yaw_to_quaternion(0.0), now,
                                           stamp))
    assert steps(commands)[0] == pytest.approx(LIMITS['a_max'] * T)


# --- the drive against its commands ------------------------------------------------------

def test_a_drive_that_does_not_follow_stops_the_truck_until_it_stands() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 12)[-1]
    x, t = START + 0.11, 11 * T
    assert last.v > 0.5
    commands = []
    for k in range(1, 30):                    # the PLC has tripped: the wheel stands
        feedback(supervisor, x, t + T * k, v=0.0)
        commands.append(supervisor.on_pose('map', x, 0.0, yaw_to_quaternion(0.0), t + T * k,
                                           round((t + T * k) * 1e9)))
        if supervisor.faults:
            break
    assert supervisor.fault.startswith('drive tracking')
    assert k * T <= 0.5 + 2 * T
    # As long as the stop takes: standing at zero clears the fault and the drive resumes.
    stopping = stand(supervisor, x, t + T * (k + 1),
                     math.ceil(commands[-1].v / STOP_STEP) * T, wheel_x=x)
    assert stops_under_control(commands[-1].v, stopping)
    feedback(supervisor, x, t + T * (k + 12), v=0.0)
    assert 'drive tracking' not in supervisor.faults      # stopped and standing: cleared


# --- fixes the wheels did not measure ------------------------------------------------------

@pytest.mark.parametrize('feedback_first', [True, False])
def test_a_fix_measured_just_before_the_first_wheel_sample_is_the_start(
        feedback_first: bool) -> None:
    """Whichever of the two came first: the stamps decide, not the order of arrival.

    Three graphs started together: the first feedback sample came 3 ms before a fix stamped
    15 ms before it (the two come by different paths).
    """
    supervisor = Supervisor.from_params(PARAMS)
    fix_stamp = round(1.0e9)
    wheels = [lambda: supervisor.on_feedback(DriveState(0.0, 0.0, 0.0, 0.0),
                                             fix_stamp + 15_000_000, 1.027)]
    fix = [lambda: supervisor.on_pose('map', START, 0.0, yaw_to_quaternion(0.0), 1.03,
                                      fix_stamp)]
    answers = [arrive() for arrive in (wheels + fix if feedback_first else fix + wheels)]
    assert DriveCommand(0.0, 0.0) in answers                # the fix was taken: a command
    assert supervisor.fault == '' and supervisor.faults_seen == 0
    assert supervisor.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))[0]
    commands = drive(supervisor, 10, t0=1.0 + T)
    assert supervisor.fault == '' and supervisor.faults_seen == 0
    assert commands[-1].v > 0.0


def test_a_fix_from_longer_before_the_first_wheel_sample_is_no_start() -> None:
    """0.2 s is the skew of the two paths allowed: an older fix is late, or its clock off."""
    supervisor = with_goal()
    supervisor.on_feedback(DriveState(0.0, 0.0, 0.0, 0.0), round(0.21e9), 0.22)
    assert supervisor.on_pose('map', START, 0.0, yaw_to_quaternion(0.0), 0.23, 0) == (
        DriveCommand(0.0, 0.0))
    assert supervisor.fault == 'pose check: no wheel odometry at the fix'


@pytest.mark.parametrize('gap', ['lost', 'hole', 'older'])
def test_a_fix_the_wheels_did_not_measure_stops_the_truck(gap: str) -> None:
    """A fix the wheels did not measure is a fault, as before the start's allowance.

    Past the newest sample by more than EXTRAPOLATE (the feedback lost), between two more
    than INTERPOLATE apart, or older than the history kept.
    """
    supervisor = with_goal()
    last = drive(supervisor, 30)[-1]                          # 3.6 s: the history is 2 s
    t = 29 * T
    assert last.v > 0.0 and supervisor.fault == ''
    x = START + 0.29
    fix = {'lost': t + 0.21, 'hole': t + 0.10, 'older': t - 2.1}[gap]
    if gap == 'hole':               # no sample for 0.21 s, then a fix from inside the gap
        feedback(supervisor, x, t + 0.21)
    stop = supervisor.on_pose('map', x, 0.0, yaw_to_quaternion(0.0), t + 0.22,
                              round(fix * 1e9))
    assert supervisor.fault == 'pose check: no wheel odometry at the fix'
    assert stop == DriveCommand(max(last.v - STOP_STEP, 0.0), last.delta)
