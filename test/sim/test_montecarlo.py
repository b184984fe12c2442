"""The Monte Carlo of docs/results.md under the node's supervisor: no false alarm, no regression.

The 200 random start/goal pairs of `scripts/reproduce_paper.py`, each truck behind
`core.supervisor.Supervisor` with the PLC's feedback every 40 ms and the NAV200's noise and
the slip of Section 5.1 (and, for the pose check, either noise model and the largest slip angle
it allows for): the checks must raise no fault on these honest drives, and every truck must
still end within the tolerance (200/200, as without them), with a pallet entry too.
"""
from __future__ import annotations

import pytest

from forklift_nav.params.params_file import node_params
from forklift_nav.sim.montecarlo import random_cases, run_batch
from forklift_nav.sim.plant import PlantParams
from forklift_nav.sim.scenario import run_scenario

CHECK_SLIP = node_params('configuration_controller')['pose_check.slip_angle']


@pytest.mark.parametrize('noise_model, slip_angle, entry_length', [
    ('per-sample', None, 0.0),           # Section 5.1: 0.1 rad
    ('bias', None, 0.0),
    ('per-sample', CHECK_SLIP, 0.0),     # the largest slip angle the pose check allows for
    ('per-sample', None, 1.2),           # a pallet entry of a fork's length (core.entry)
])
def test_every_supervised_truck_reaches_its_goal_without_a_fault(
        noise_model: str, slip_angle: float | None, entry_length: float) -> None:
    cases = random_cases(200, seed=2026)
    plant = PlantParams.from_config(**({} if slip_angle is None else {'slip_angle': slip_angle}))
    result = run_batch(cases, seed=7, supervised=True, noise_model=noise_model, plant=plant,
                       entry_length=entry_length)
    assert int(result.faults.sum()) == 0, [i for i, f in enumerate(result.faults) if f]
    assert int(result.within_tolerance.sum()) == 200 and int(result.reached.sum()) == 200
    # The controller reports reached after the true pose has settled within the tolerance.
    assert (result.time_to_within_tolerance < result.time_to_reached).all()


@pytest.mark.parametrize('noise_model', ['per-sample', 'bias'])
def test_a_batch_gives_the_scenario_runners_times_to_the_goal(noise_model) -> None:
    """One meaning of each time: a batch of one drive and `run_scenario` agree to the bit."""
    cases = random_cases(2, seed=5)
    batch = run_batch(cases, seed=11, noise_model=noise_model, duration=30.0)
    for i, (start, goal) in enumerate(cases):
        alone = run_batch([(start, goal)], seed=11, noise_model=noise_model, duration=30.0)
        single = run_scenario(start, goal, seed=11, noise_model=noise_model, duration=30.0)
        assert alone.time_to_reached[0] == single.time_to_reached
        assert alone.time_to_within_tolerance[0] == single.time_to_within_tolerance
        assert alone.reached[0] == single.reached and alone.within_tolerance[0]
        assert alone.final_xy_error[0] == pytest.approx(single.final_xy_error, abs=1e-9)
        # In a batch, every truck draws its own noise: other values, the same kind of drive.
        assert batch.reached[i] and batch.within_tolerance[i]
