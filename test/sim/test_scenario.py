"""The paper's simulated scenarios (Sections 5-6) through the scenario runner's library."""
import math

import pytest

from forklift_nav.sim.scenario import run_scenario


@pytest.mark.parametrize('start, k_v1, epsilon', [
    ((3.0, 3.0, 0.0), 0.5, 0.005),                     # Figs. 6-9, backward
    ((0.0, 0.0, 0.5 * math.pi), 0.5, 0.005),           # Figs. 10-13, rho = 0
    ((-5.55, 1.58, -0.71), 0.3, 0.01),                 # Section 6, forward
    ((4.75, -1.3, -0.16), 0.3, 0.01),                  # Section 6, backward
])
def test_the_papers_scenarios_are_reached_within_the_tolerance(start, k_v1, epsilon):
    result = run_scenario(start, (0.0, 0.0, 0.0), k_v1=k_v1, epsilon=epsilon)
    assert result.reached
    assert result.final_xy_error <= 0.02 and result.final_yaw_error <= 0.01
