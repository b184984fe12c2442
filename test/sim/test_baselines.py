"""The baseline laws run on our truck and do what their projects' laws do."""
import math

import pytest

from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.modes import Mode
from forklift_nav.core.navigation import BACKWARD
from forklift_nav.sim.baselines import dock_staging_pose, DockingGains
from forklift_nav.sim.scenario import make_controller, run_scenario


@pytest.mark.parametrize('law', ['graceful', 'astolfi'])
@pytest.mark.parametrize('start', [(-3.0, 0.0, 0.0), (3.0, 0.0, 0.0), (-3.0, 1.0, 0.0)])
def test_a_baseline_arrives_near_a_goal_ahead_or_behind(law, start):
    result = run_scenario(start, (0.0, 0.0, 0.0), noise=False, slip=False, duration=40.0)
    assert result.reached
    result = run_scenario(start, (0.0, 0.0, 0.0), law=law, noise=False, slip=False,
                          duration=40.0)
    assert result.reached and result.final_xy_error < 0.03


def test_graceful_turns_in_place_to_the_heading_at_the_end():
    result = run_scenario((-2.0, 0.5, 0.0), (0.0, 0.0, 1.0), law='graceful', noise=False,
                          slip=False, duration=40.0)
    assert result.reached and result.final_yaw_error <= 0.01


def test_astolfi_stops_on_rho_alone_and_keeps_a_heading_error():
    result = run_scenario((-2.0, 0.5, 0.0), (0.0, 0.0, 1.0), law='astolfi', noise=False,
                          slip=False, duration=40.0)
    assert result.reached and result.final_xy_error < 0.01
    assert result.final_yaw_error > 0.01


def test_graceful_decides_the_direction_every_cycle_astolfi_once():
    graceful, astolfi = make_controller('graceful'), make_controller('astolfi')
    for c in (graceful, astolfi):
        c.set_goal(Pose2D(0.0, 0.0, 0.0))
        c.step(Pose2D(-3.0, 0.0, 0.0))
        c.step(Pose2D(-3.0, 0.0, math.pi))
    assert graceful.direction == BACKWARD and astolfi.direction != BACKWARD


# --- the Nav2 docking server ---------------------------------------------------------------

DOCK = (1.0, 2.0, 0.8)


def test_the_staging_pose_is_the_dock_moved_back_along_its_own_axis():
    dock = Pose2D(1.0, 2.0, 0.5 * math.pi)
    assert dock_staging_pose(dock, DockingGains()) == pytest.approx((1.0, 1.3, 0.5 * math.pi))
    turned = dock_staging_pose(dock, DockingGains(staging_x_offset=-1.0, staging_yaw_offset=0.2))
    assert turned == pytest.approx((1.0, 1.0, 0.5 * math.pi + 0.2))


def test_docking_aims_past_the_dock_on_its_axis():
    docking = make_controller('docking')
    docking.set_goal(Pose2D(*DOCK))
    c, s = math.cos(DOCK[2]), math.sin(DOCK[2])
    assert docking.staging == pytest.approx((DOCK[0] - 0.7 * c, DOCK[1] - 0.7 * s, DOCK[2]))
    assert docking.target == pytest.approx((DOCK[0] + 0.25 * c, DOCK[1] + 0.25 * s, DOCK[2]))


@pytest.mark.parametrize('start', [(-3.0, 0.0, 0.0), (3.0, 0.0, 0.0), (-3.0, 1.0, 0.0),
                                   (0.0, 2.0, math.pi)])
def test_docking_docks_from_ahead_behind_and_aside(start):
    result = run_scenario(start, (0.0, 0.0, 0.0), law='docking', noise=False, slip=False,
                          duration=30.0)
    # Stopped short of the dock once within docking_threshold, the truck rolls on a little.
    assert result.reached and result.final_xy_error < 0.05
    assert result.final_pose[0] < 0.0 and result.mode_times['approaching'] > 0.0


def test_docking_passes_the_staging_pose_then_approaches_forward():
    result = run_scenario((-3.0, -1.0, 2.0), DOCK, law='docking', noise=False, slip=False,
                          duration=40.0, record=True)
    assert result.reached
    trace = result.trace
    first = trace.mode.index('approaching')
    x, y, theta = trace.true_pose[first]
    sx, sy, stheta = dock_staging_pose(Pose2D(*DOCK), DockingGains())
    # navigate_to_pose ends within Nav2's goal-checker tolerances of the staging pose.
    assert math.hypot(x - sx, y - sy) < 0.25
    assert abs(math.remainder(theta - stheta, 2.0 * math.pi)) < 0.25
    last = trace.mode.index('reached')
    assert set(trace.mode[first:last]) == {'approaching'}
    assert min(trace.v_d[first:last]) >= 0.0


def test_docking_skips_the_staging_leg_near_the_staging_pose():
    near, far = make_controller('docking'), make_controller('docking')
    for c in (near, far):
        c.set_goal(Pose2D(0.0, 0.0, 0.0))
    near.step(Pose2D(-0.8, 0.1, 0.2))
    far.step(Pose2D(-0.7, 0.0, 0.6))
    assert near.mode is Mode.APPROACHING and far.mode is not Mode.APPROACHING


def test_docking_is_done_near_the_dock_whatever_the_heading():
    result = run_scenario((-0.7, 0.2, 0.25), (0.0, 0.0, 0.0), law='docking', noise=False,
                          slip=False, duration=20.0)
    assert result.reached and result.final_xy_error < 0.05
    assert result.final_yaw_error > 0.1
