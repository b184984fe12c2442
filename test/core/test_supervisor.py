"""The supervisor's rules with the shipped parameters, without DDS.

Goals in another frame, with NaN or inf, with a quaternion that is no rotation about z, or
outside the workspace are refused and counted, and leave the truck as it was; an empty frame
cancels. A stale pose or a pose that jumps further than the truck can move stops it; it drives
on once poses are fresh again (after a jump: consistent for `RECOVERY_POSES` poses).
"""
from __future__ import annotations

import itertools
import math

import pytest

from forklift_nav.core.control_laws import DriveCommand
from forklift_nav.core.geometry import yaw_to_quaternion
from forklift_nav.core.supervisor import RECOVERY_POSES, Supervisor, SupervisorConfig
from forklift_nav.params.params_file import node_params

PARAMS = node_params('configuration_controller')
T = PARAMS['period']
TIMEOUT = PARAMS['pose_timeout']
# How far a pose may move from the last one, T later, before it counts as a jump.
REACH = 1.5 * PARAMS['limits.v_max'] * T + PARAMS['jump_margin']
START = -3.0                                    # the truck drives from (START, 0) to the origin


def with_goal(x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> Supervisor:
    """A supervisor of the shipped parameters with an accepted goal."""
    supervisor = Supervisor.from_params(PARAMS)
    assert supervisor.on_goal('map', (x, y, 0.0), yaw_to_quaternion(theta))[0]
    return supervisor


def pose(supervisor: Supervisor, x: float, now: float, frame: str = 'map',
         y: float = 0.0, quaternion: tuple[float, ...] = yaw_to_quaternion(0.0),
         ) -> DriveCommand | None:
    """Feed one pose facing +x; the supervisor's answer."""
    return supervisor.on_pose(frame, x, y, quaternion, now)


def drive(supervisor: Supervisor, samples: int, t0: float = 0.0) -> list[DriveCommand]:
    """Poses at 10 Hz, moving 1 cm per sample from START; the commands answering them."""
    return [pose(supervisor, START + 0.01 * k, t0 + T * k) for k in range(samples)]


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


def test_an_empty_frame_cancels_the_goal_and_stops_the_truck() -> None:
    supervisor = with_goal()
    assert drive(supervisor, 5)[-1].v > 0.0
    assert supervisor.on_goal('', (9.0, 9.0, 0.0), yaw_to_quaternion(0.0)) == (
        True, 'cancelled (empty frame_id)')
    assert pose(supervisor, START + 0.05, 0.5).v == 0.0
    report = supervisor.report()
    assert report.goal is None and report.mode == 'idle'
    assert (supervisor.goals_accepted, supervisor.goals_refused) == (1, 0)


def test_cancel_stops_the_truck_at_once_and_forgets_the_goal() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 8)[-1]
    assert last.v > 0.0
    supervisor.cancel()
    assert pose(supervisor, START + 0.08, 0.8) == DriveCommand(0.0, last.delta)
    assert supervisor.report().goal is None and supervisor.report().mode == 'idle'
    assert supervisor.on_tick(0.8 + 2 * TIMEOUT).v == 0.0         # poses stopping still count


# --- stale poses -------------------------------------------------------------------------

def test_with_nothing_heard_and_nothing_to_do_there_is_no_fault() -> None:
    supervisor = Supervisor.from_params(PARAMS)
    assert supervisor.on_tick(100.0) is None and supervisor.fault == ''
    assert supervisor.on_goal('map', (1.0, 0.0, 0.0), yaw_to_quaternion(0.0))[0]
    assert supervisor.on_tick(100.0) == DriveCommand(0.0, 0.0)   # a goal but no pose yet
    assert supervisor.fault.startswith('stale pose')


def test_a_stale_pose_stops_the_truck_until_a_fresh_one_arrives() -> None:
    supervisor = with_goal()
    last = drive(supervisor, 8)[-1]
    t = 7 * T
    assert last.v > 0.0
    assert supervisor.on_tick(t + TIMEOUT - 0.01) is None          # not yet
    stop = supervisor.on_tick(t + TIMEOUT + 0.01)
    assert stop == DriveCommand(0.0, last.delta)                   # the wheel stays where it is
    assert supervisor.fault.startswith('stale pose')
    assert supervisor.report().mode == 'stopped by fault'
    assert supervisor.on_tick(t + 1.0) == stop                     # and again at every tick
    fresh = pose(supervisor, START + 0.08, t + 1.0)
    assert supervisor.fault == '' and fresh.v > 0.0                # one fresh pose is enough
    assert supervisor.report().mode != 'stopped by fault'


def test_a_reached_goal_holds_zero_through_faults_until_the_next_goal() -> None:
    supervisor = with_goal(START)                   # the truck stands on its goal
    t = 0.0
    while supervisor.report().mode != 'reached':
        assert t < 10.0, 'the goal under the truck is never reached'
        pose(supervisor, START, t)
        t += T
    assert supervisor.on_tick(t + TIMEOUT).v == 0.0                # a stale pose: a fault
    assert supervisor.fault.startswith('stale pose')
    t += TIMEOUT + T
    off = START + 1.5                                # and a jump on top of it
    assert pose(supervisor, off, t).v == 0.0 and supervisor.fault.startswith('pose jump')
    commands = [pose(supervisor, off, t + T * k) for k in range(1, RECOVERY_POSES + 6)]
    assert supervisor.fault == '' and supervisor.report().mode == 'reached'
    assert all(c.v == 0.0 for c in commands)         # 1.5 m off its goal: still zero
    assert supervisor.on_goal('map', (0.0, 0.0, 0.0), yaw_to_quaternion(0.0))[0]
    assert pose(supervisor, off, t + T * (RECOVERY_POSES + 6)).v != 0.0   # the next goal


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
    assert supervisor.on_tick(9 * T).v == 0.0 and supervisor.fault.startswith('stale pose')


def test_a_new_goal_does_not_clear_a_fault() -> None:
    supervisor = with_goal()
    drive(supervisor, 5)
    supervisor.on_tick(1.0)
    assert supervisor.on_goal('map', (2.0, 0.0, 0.0), yaw_to_quaternion(0.0))[0]
    assert supervisor.report().mode == 'stopped by fault'
    assert supervisor.on_tick(1.1).v == 0.0
    assert pose(supervisor, START + 0.05, 1.2).v > 0.0             # a fresh pose clears it
    assert supervisor.report().goal == pytest.approx((2.0, 0.0, 0.0))


# --- pose jumps --------------------------------------------------------------------------

def test_a_pose_jump_stops_the_truck_until_enough_poses_agree() -> None:
    supervisor = with_goal()
    assert drive(supervisor, 5)[-1].v > 0.0
    jumped = START + 0.04 + REACH + 0.01
    assert pose(supervisor, jumped, 5 * T).v == 0.0
    assert supervisor.fault.startswith('pose jump')
    after = [pose(supervisor, jumped, (6 + k) * T).v for k in range(RECOVERY_POSES)]
    assert after[:-1] == [0.0] * (RECOVERY_POSES - 1)              # still distrusted
    assert after[-1] > 0.0 and supervisor.fault == ''


def test_a_jump_while_recovering_starts_the_count_again() -> None:
    supervisor = with_goal()
    drive(supervisor, 5)
    x, t = START + 0.04, 4 * T
    for _ in range(2):                                             # a jump, and one more later
        x, t = x + REACH + 0.01, t + T
        assert pose(supervisor, x, t).v == 0.0
        for _ in range(RECOVERY_POSES - 2):
            t += T
            assert pose(supervisor, x, t).v == 0.0
    assert pose(supervisor, x, t + T).v == 0.0                     # RECOVERY_POSES - 1 agree
    assert pose(supervisor, x, t + 2 * T).v > 0.0


def test_what_counts_as_a_jump_grows_with_the_time_between_poses() -> None:
    supervisor, prompt = with_goal(), with_goal()
    drive(supervisor, 5)
    drive(prompt, 5)
    x = START + 0.04 + REACH - 0.01
    assert pose(supervisor, x, 5 * T).v > 0.0                      # within reach: no jump
    assert supervisor.fault == ''
    dt = 0.5                                                       # a late pose may be further
    far = x + 1.5 * PARAMS['limits.v_max'] * dt + PARAMS['jump_margin'] - 0.01
    assert pose(supervisor, far, 5 * T + dt).v > 0.0
    assert supervisor.fault == ''
    assert pose(prompt, far, 5 * T).v == 0.0                       # the same move in one T
    assert prompt.fault.startswith('pose jump')


# --- parameters --------------------------------------------------------------------------

@pytest.mark.parametrize('name, value, words', [
    ('pose_timeout', 0.0, 'must be > 0'),
    ('jump_margin', -0.1, 'must be > 0'),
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
    supervisor = with_goal(0.0, 2.0, 1.5)          # 3.6 m away and to the side: v and delta ramp
    dt = 1.0 / rate
    commands = []
    for k in range(round(3.0 * rate)):              # 3 s, the truck held at its start
        t = k * dt
        commands.append(supervisor.on_pose('map', START, 0.0, yaw_to_quaternion(0.0), t,
                                           round(t * 1e9) if stamped else None))
    dv, ddelta = steps(commands)
    interval = min(dt, T)                            # never more than one period T
    assert dv <= LIMITS['a_max'] * interval + 1e-12
    assert ddelta <= LIMITS['delta_rate_max'] * interval + 1e-12
    assert dv > 0.9 * LIMITS['a_max'] * interval     # and it does ramp at the limit
    assert max(abs(c.v) for c in commands) > 0.5


def test_the_stamps_count_not_the_arrival_times() -> None:
    """Poses that arrive in a burst were still measured T apart: full steps, as offline."""
    supervisor = with_goal(0.0, 2.0, 1.5)
    commands = [supervisor.on_pose('map', START, 0.0, yaw_to_quaternion(0.0), 1.0 + 1e-4 * k,
                                   round(k * T * 1e9)) for k in range(20)]
    assert steps(commands)[0] == pytest.approx(LIMITS['a_max'] * T)
