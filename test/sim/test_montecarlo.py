"""The Monte Carlo of README "Results" under the node's supervisor: no false alarm, no regression.

The 200 random start/goal pairs of `scripts/reproduce_paper.py`, each truck behind
`core.supervisor.Supervisor` with the PLC's feedback every 40 ms and the NAV200's noise and
the slip of Section 5.1: the checks must raise no fault on these honest drives, and every
truck must still end within the tolerance (200/200, as without them).
"""
from __future__ import annotations

from forklift_nav.params.params_file import node_params
from forklift_nav.sim.montecarlo import random_cases, run_batch

PARAMS = node_params('configuration_controller')


def test_every_supervised_truck_reaches_its_goal_without_a_fault() -> None:
    cases = random_cases(200, seed=2026)
    result = run_batch(cases, seed=7, supervised=True)
    reached = result.reached(PARAMS['xy_tolerance'], PARAMS['yaw_tolerance'])
    assert int(result.faults.sum()) == 0, [i for i, f in enumerate(result.faults) if f]
    assert int(reached.sum()) == 200
