"""The paper's simulated scenarios (Sections 5-6) through the scenario runner's library."""
import math

import pytest

from forklift_nav.sim.plant import PlantParams, PoseNoise
from forklift_nav.sim.scenario import make_controller, PAPERS_LAWS, run_scenario

FIGS_6_9 = {'k_v1': 0.5, 'epsilon': 0.005}      # the gains of Section 5.1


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


@pytest.mark.parametrize('law', ['nominal', 'robust'])
def test_the_slip_alone_keeps_the_papers_laws_from_settling(law):
    """Figs. 6-9 without any noise: the slip of Section 5.1 leaves the laws turning."""
    kwargs = {'law': law, 'noise': False, 'duration': 40.0, **FIGS_6_9, **PAPERS_LAWS}
    slipping = run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), **kwargs)
    assert slipping.time_to_within_tolerance is None
    assert slipping.final_xy_error > 0.01 or slipping.final_yaw_error > 0.05
    exact = run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), slip=False, **kwargs)
    assert exact.time_to_within_tolerance is not None and exact.final_xy_error < 1e-4


@pytest.mark.parametrize('law', ['nominal', 'robust'])
def test_with_a_bias_the_papers_laws_end_at_minus_the_offset(law):
    """The bias reading of the noise: the laws settle on the measured goal (Figs. 6-9)."""
    offset = PoseNoise(PlantParams.from_config(), 'bias', seed=4).bias
    result = run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), law=law, noise_model='bias',
                          seed=4, slip=False, duration=40.0, **FIGS_6_9, **PAPERS_LAWS)
    # The position at minus the offset; the heading within the tolerance (the laws drive
    # rho, alpha and phi to 0, and theta~ only follows as rho -> 0).
    assert result.final_pose[:2] == pytest.approx([-offset[0], -offset[1]], abs=5e-4)
    assert result.time_to_within_tolerance is not None
    # Per sample, the same bounds keep both laws off the goal.
    noisy = run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), law=law, seed=4, slip=False,
                         duration=40.0, **FIGS_6_9, **PAPERS_LAWS)
    assert noisy.time_to_within_tolerance is None


def test_the_two_times_to_the_goal_and_the_mode_times_agree_with_the_trace():
    result = run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), duration=40.0, record=True)
    cfg = make_controller('robust').config
    trace = result.trace
    first_reached = trace.mode.index('reached')
    assert result.reached and result.time_to_reached == pytest.approx(trace.t[first_reached])
    # The true pose after each period (the next sample) is inside from the last entry on.
    inside = [math.hypot(x, y) <= cfg.xy_tolerance
              and abs(math.remainder(th, 2 * math.pi)) <= cfg.yaw_tolerance
              for x, y, th in trace.true_pose[1:]]
    last_entry = next(k for k in range(len(inside), 0, -1) if not inside[k - 1])
    assert result.time_to_within_tolerance == pytest.approx(trace.t[last_entry + 1])
    assert result.time_to_within_tolerance < result.time_to_reached   # settle_time and more
    assert sum(result.mode_times.values()) == pytest.approx(40.0)
    assert result.mode_times['reached'] == pytest.approx(40.0 - result.time_to_reached)
    assert set(result.mode_times) == set(trace.mode)
    # The laws alone (no final approach) never report reached, though the true pose settles:
    # only time_to_within_tolerance can judge them.
    alone = run_scenario((3.0, 3.0, 0.0), (0.0, 0.0, 0.0), duration=20.0, slip=False,
                         noise=False, law='robust', **PAPERS_LAWS)
    assert alone.time_to_reached is None and alone.time_to_within_tolerance is not None
    assert alone.mode_times == {'backward': 20.0}
