"""The baseline laws run on our truck and do what their projects' laws do."""
import math

import pytest

from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.navigation import BACKWARD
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
