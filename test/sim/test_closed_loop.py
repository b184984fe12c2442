"""`sim.closed_loop`: the sample clock, the feedback it feeds, one loop for one or many trucks."""
from __future__ import annotations

import numpy as np
import pytest

from forklift_nav.core.supervisor import Supervisor
from forklift_nav.params.params_file import node_params
from forklift_nav.sim.closed_loop import (
    ClosedLoop,
    ControllerBrain,
    FEEDBACK_PERIOD,
    sample_steps,
    sample_time,
    SupervisorBrain,
)
from forklift_nav.sim.plant import PlantParams, Truck
from forklift_nav.sim.scenario import make_controller

PLANT = PlantParams.from_config()
T = 0.125


def test_samples_fall_on_the_nearest_plc_cycle() -> None:
    steps = [sample_steps(k, T, 100.0) for k in range(8)]
    assert set(steps) == {12, 13}
    assert sum(steps) == 100                   # 8 samples of 0.125 s are exactly 1 s
    assert sample_time(8, T, 100.0) == 1.0


def test_supervisor_gets_stamped_fixes_and_the_feedback_every_40_ms() -> None:
    brain = SupervisorBrain(Supervisor.from_params(node_params('configuration_controller')))
    t0 = 1_797_000_000 * 10**9
    loop = ClosedLoop(Truck(PLANT, (1.0, 0.0, 0.0), seed=2), [brain], 0.1, t0_ns=t0,
                      arrival_delay=1e-3, record_feedback=True)
    first = loop.feed(-FEEDBACK_PERIOD)
    assert [ns for ns, _, _ in first] == [t0 - 40_000_000]
    assert loop.set_goal(0, (0.0, 0.0, 0.0))
    samples = [loop.sample() for _ in range(20)]
    assert [s.stamp_ns for s in samples] == [t0 + k * 100_000_000 for k in range(20)]
    fed = [ns for s in samples for ns, _, _ in s.feedback]
    assert fed == [t0 + k * 100_000_000 + j * 40_000_000 for k in range(20) for j in (1, 2)]
    assert brain.supervisor.faults_seen == 0
    assert loop.path_length[0] > 0.0            # it drove: the supervisor trusted its fixes


def test_a_batch_drives_as_its_trucks_alone() -> None:
    """The same trucks, one loop of two and two loops of one: the same drives (no noise)."""
    cases = [((2.0, 1.0, 0.5), (0.0, 0.0, 0.0)), ((-1.0, 2.0, -2.0), (0.5, 0.0, 1.0))]

    def loop_of(starts: list[tuple[float, float, float]]) -> ClosedLoop:
        pose = tuple(np.array(a) for a in zip(*starts, strict=True)) if len(starts) > 1 \
            else starts[0]
        brains = [ControllerBrain(make_controller('robust')) for _ in starts]
        return ClosedLoop(Truck(PLANT, pose, noise=False), brains, T)

    batch = loop_of([start for start, _ in cases])
    alone = [loop_of([start]) for start, _ in cases]
    for i, (_, goal) in enumerate(cases):
        batch.set_goal(i, goal)
        alone[i].set_goal(0, goal)
    for _ in range(160):
        batch.sample()
        for loop in alone:
            loop.sample()
    for i, loop in enumerate(alone):
        assert batch.xy_error[i] == pytest.approx(loop.xy_error[0], abs=1e-9)
        assert batch.path_length[i] == pytest.approx(loop.path_length[0], rel=1e-9)
        assert batch.direction_switches[i] == loop.direction_switches[0]
        assert batch.mode_times[i] == pytest.approx(loop.mode_times[0])


def test_a_retired_truck_keeps_its_figures() -> None:
    starts = tuple(np.array(a) for a in ((2.0, -2.0), (0.0, 1.0), (0.0, 0.0)))
    loop = ClosedLoop(Truck(PLANT, starts, noise=False),
                      [ControllerBrain(make_controller('robust')) for _ in range(2)], T)
    loop.set_goal(0, (0.0, 0.0, 0.0))
    loop.set_goal(1, (0.0, 1.0, 0.0))
    for _ in range(8):
        loop.sample()
    path = loop.path_length.copy()
    loop.retire(np.array([True, False]))
    for _ in range(16):
        loop.sample()
    assert list(loop.active) == [1]
    assert loop.path_length[0] == path[0]
    assert loop.path_length[1] > path[1]


def test_brains_and_trucks_must_match() -> None:
    with pytest.raises(ValueError, match='1 brains for 2 trucks'):
        ClosedLoop(Truck(PLANT, tuple(np.zeros(2) for _ in range(3))),
                   [ControllerBrain(make_controller('robust'))], T)
