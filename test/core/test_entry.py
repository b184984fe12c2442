"""The pallet entry: staged behind the goal on its axis, then the forks in straight."""
from __future__ import annotations

import math

import pytest

from forklift_nav.core.controller import ConfigurationController, Mode
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.entry import staging_pose, staging_tolerances
from forklift_nav.core.geometry import Pose2D, relative
from forklift_nav.core.odometry import roll
from forklift_nav.params.params_file import node_params
from forklift_nav.sim.scenario import run_scenario

PARAMS = node_params('configuration_controller')
GOAL = Pose2D(0.0, 0.0, 0.0)
ENTRY = 1.2                     # [m] a fork's length


def test_the_staging_pose_is_behind_the_goal_on_its_axis() -> None:
    staged = staging_pose(Pose2D(1.0, 2.0, 0.5 * math.pi), ENTRY)
    assert staged == pytest.approx(Pose2D(1.0, 0.8, 0.5 * math.pi))


def test_the_staging_tolerances_leave_the_entry_half_the_goals() -> None:
    xy, yaw = staging_tolerances(0.02, 0.01, ENTRY)
    assert yaw == pytest.approx(0.0025)
    assert xy + ENTRY * math.sin(yaw) == pytest.approx(0.5 * 0.02)


@pytest.mark.parametrize('bad, words', [({'entry_length': 5.0}, 'leaves no lateral'),
                                        ({'entry_length': 1.2, 'final_radius': 0.0},
                                         'needs the final approach')])
def test_an_entry_the_controller_cannot_drive_is_refused(bad: dict[str, float],
                                                         words: str) -> None:
    with pytest.raises(ValueError, match=words):
        ControllerConfig.from_params(PARAMS, **bad)


@pytest.mark.parametrize('start', [(-4.0, 1.0, 0.4), (2.0, 2.0, 2.0), (0.5, -0.3, 3.0)])
def test_the_forks_go_in_straight_along_the_goals_axis(start: tuple[float, float, float]
                                                        ) -> None:
    result = run_scenario(start, (0.0, 0.0, 0.0), duration=60.0, record=True,
                          entry_length=ENTRY)
    trace = result.trace
    assert trace is not None and result.reached
    inside = [k for k, m in enumerate(trace.mode) if m == 'entering']
    assert inside and trace.mode.index('entering') == inside[0]
    first = inside[0]
    assert trace.true_pose[first][0] <= -ENTRY + 0.02        # the forks still outside
    # The wheel rolls only straight and forward (while it swings straight, it stands).
    assert all(trace.v_d[k] == 0.0 or (trace.delta_d[k] == 0.0 and trace.v_d[k] > 0.0)
               for k in inside)
    # From the entry on, the TRUE pose keeps to the axis and the heading: within the half of
    # the tolerances the staging leaves for the entry (core.entry), and reached within them.
    after = trace.true_pose[first:]
    assert max(abs(y) for _, y, _ in after) <= 0.5 * 0.02
    assert max(abs(theta) for _, _, theta in after) <= 0.01
    assert math.hypot(*result.final_pose[:2]) <= 0.02


def drive(c: ConfigurationController, pose: Pose2D, shift: float = 0.0) -> Pose2D:
    """One sample: a fix `shift` to the left of the true pose, then T of the command."""
    c.step(Pose2D(pose.x, pose.y + shift, pose.theta), odometry=pose)
    moved, _ = roll(pose, c.command.v * c.config.gains.period, c.command.delta,
                    c.config.wheelbase)
    return moved


def test_off_the_axis_in_the_pallet_the_truck_backs_out_and_enters_again() -> None:
    """From the entry on, the fixes put the truck 3 cm off the axis: no turn; out, in again."""
    c = ConfigurationController(ControllerConfig.from_params(PARAMS, entry_length=ENTRY))
    c.set_goal(GOAL)
    pose = staging_pose(GOAL, ENTRY)
    while c.mode is not Mode.ENTERING:
        pose = drive(c, pose)
    modes = []
    for _ in range(600):
        pose = drive(c, pose, shift=0.03)
        modes.append(c.mode)
        if c.mode is Mode.ENTERING and Mode.HOLDING in modes:
            break
    assert Mode.REACHED not in modes
    in_pallet = modes[:modes.index(Mode.APPROACHING)]       # until it backs out
    assert set(in_pallet) == {Mode.ENTERING, Mode.HOLDING}
    assert c.mode is Mode.ENTERING
    assert relative(GOAL, pose).x <= -ENTRY + 0.02            # out again before it enters


def test_a_restart_in_the_pallet_backs_out_and_enters_again() -> None:
    """After a fault stop the entry starts again from its staging pose, as a new one would."""
    c = ConfigurationController(ControllerConfig.from_params(PARAMS, entry_length=ENTRY))
    c.set_goal(GOAL)
    pose = staging_pose(GOAL, ENTRY)
    while relative(GOAL, pose).x < -0.6:           # halfway in
        pose = drive(c, pose)
    assert c.mode is Mode.ENTERING
    while c.command.v != 0.0:                      # the supervisor's controlled stop
        c.brake()
        pose, _ = roll(pose, c.command.v * c.config.gains.period, c.command.delta,
                       c.config.wheelbase)
    c.restart()
    modes = []
    while c.mode is not Mode.ENTERING and len(modes) < 400:
        pose = drive(c, pose)
        modes.append(c.mode)
        if relative(GOAL, pose).x > -ENTRY + 0.02:      # the forks still in: along the axis
            assert c.mode in (Mode.STARTING, Mode.HOLDING, Mode.APPROACHING)
    assert Mode.APPROACHING in modes                    # backed out
    assert c.mode is Mode.ENTERING and relative(GOAL, pose).x <= -ENTRY + 0.02


@pytest.mark.parametrize('start', [(-1.15, 0.1, 0.0), (-1.1, 0.15, 0.0)])
def test_staging_beside_the_axis_no_move_takes_the_forks_further_in(
        start: tuple[float, float, float]) -> None:
    """Just in front of the staging pose and off the axis: no leg towards the pallet."""
    c = ConfigurationController(ControllerConfig.from_params(PARAMS, entry_length=ENTRY))
    c.set_goal(GOAL)
    pose = Pose2D(*start)
    for _ in range(300):
        pose = drive(c, pose)
        if c.mode is Mode.ENTERING:
            break
        assert relative(GOAL, pose).x <= start[0] + 0.002, c.mode      # never further in
    assert c.mode is Mode.ENTERING
