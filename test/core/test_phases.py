"""The controller's phases: one table of transitions, kept, every entry taken, as documented."""
from __future__ import annotations

import copy
import math

from kinematic_loop import start_pose
import numpy as np
import pytest

from forklift_nav.core import phase
from forklift_nav.core.controller import ConfigurationController, TransitionError
from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.geometry import Pose2D
from forklift_nav.core.goal_checker import GoalChecker, GoalVerdict
from forklift_nav.core.modes import Mode
from forklift_nav.core.navigation import BACKWARD, FORWARD
from forklift_nav.core.phase import TRANSITIONS
from forklift_nav.core.progress_checker import ProgressChecker
from forklift_nav.params.params_file import node_params
from forklift_nav.sim.closed_loop import ClosedLoop, ControllerBrain
from forklift_nav.sim.montecarlo import random_cases
from forklift_nav.sim.plant import PlantParams, Truck

PARAMS = node_params('configuration_controller')
GOAL = Pose2D(0.0, 0.0, 0.0)
ALL = {(a, b) for a, targets in TRANSITIONS.items() for b in targets}


def controller(**overrides: object) -> ConfigurationController:
    return ConfigurationController(ControllerConfig.from_params(PARAMS, **overrides))


def documented() -> dict[Mode, frozenset[Mode]]:
    """The table of core/phase.py's docstring."""
    assert phase.__doc__ is not None
    table: dict[Mode, frozenset[Mode]] = {}
    row: Mode | None = None
    for line in phase.__doc__.splitlines():
        cells = [c.strip() for c in line.strip()[1:-1].split('|')]
        if len(cells) != 2 or not (cells[0] in {m.value for m in Mode} or cells[0] == ''):
            continue
        row = Mode(cells[0]) if cells[0] else row        # an empty "from" goes on
        assert row is not None
        targets = {Mode(t.strip()) for t in cells[1].split(',') if t.strip()}
        table[row] = table.get(row, frozenset()) | targets
    return table


def test_the_docstring_shows_the_table() -> None:
    assert documented() == TRANSITIONS
    assert set(TRANSITIONS) == set(Mode) - {Mode.STOPPED}     # the supervisor's, no phase


def test_a_transition_off_the_table_is_refused() -> None:
    c = controller()
    with pytest.raises(TransitionError, match='idle -> reached'):
        c._switch(Mode.REACHED, None)


Seen = dict[Mode, ConfigurationController]


def seen_at(seen: Seen, c: ConfigurationController) -> None:
    """Keep a copy of `c` at the first sample of each mode."""
    if c.mode not in seen:
        seen[c.mode] = copy.deepcopy(c)


def drive_corpus(seen: Seen) -> list[ConfigurationController]:
    """Controllers after drives that take the phases' own transitions, pallet entries too."""
    cases = random_cases(60, seed=7, half_width=3.0)
    cases += [((0.05, 0.02, 0.3), (0.0, 0.0, 0.0)),        # starts inside final_radius
              ((0.3, 0.0, 0.0), (0.0, 0.0, 0.0)),          # behind the goal, on its axis
              ((0.0, 0.4, 3.0), (0.0, 0.0, 0.0))]
    entries = random_cases(12, seed=8, half_width=3.0)
    entries += [((-1.4, 0.0, 0.02), (0.0, 0.0, 0.0)),     # on the axis, behind staging
                ((-1.2, 0.0, 0.0), (0.0, 0.0, 0.0))]      # at the staging pose
    starts = tuple(np.array(axis) for axis in zip(*(c[0] for c in cases + entries),
                                                  strict=True))
    brains = [ControllerBrain(controller()) for _ in cases]
    brains += [ControllerBrain(controller(entry_length=1.2)) for _ in entries]
    cases += entries
    loop = ClosedLoop(Truck(PlantParams.from_config(), starts, seed=7), brains, 0.125)
    for i, case in enumerate(cases):
        loop.set_goal(i, case[1])
    for _ in range(round(40.0 / loop.period)):
        loop.sample()
        for brain in brains:
            seen_at(seen, brain.controller)
    return [b.controller for b in brains]


def escapes(seen: Seen) -> list[ConfigurationController]:
    """Remark 2 stalls, forward and backward, and the three ways the escape hands over."""
    found = []
    for direction in (FORWARD, BACKWARD):
        stalled = start_pose(2.0, 0.5 * math.pi, 1.0, direction)
        behind = Pose2D(2.0 * direction, 0.5, 0.0)       # the goal behind, off the line
        for after in (stalled, behind, Pose2D(0.05, 0.0, 0.0)):
            c = controller(phi_max=2.0, law='nominal')
            c.set_goal(GOAL)
            while c.mode is not Mode.ESCAPING:
                c.step(stalled)
            seen_at(seen, c)
            while c.mode is Mode.ESCAPING:
                c.step(after)
            found.append(c)
    return found


def remark_4() -> ConfigurationController:
    """A truck carried far off while it holds goes back to the laws."""
    c = controller()
    c.set_goal(GOAL)
    while c.mode is not Mode.HOLDING:
        c.step(Pose2D(0.05, 0.0, 0.0))
    while c.mode is Mode.HOLDING:
        c.step(Pose2D(2.0, 0.0, 0.0), odometry=Pose2D(0.0, 0.0, 0.0))
    return c


def settled_then(moved: Pose2D) -> ConfigurationController:
    """A truck settling on the goal, then carried to `moved` (the wheels tell): a move."""
    c = controller()
    c.set_goal(GOAL)
    while c.mode is not Mode.SETTLING:
        c.step(GOAL, odometry=GOAL)
    while c.mode is Mode.SETTLING:
        c.step(moved, odometry=moved)
    return c


def flipped() -> ConfigurationController:
    """A backward drive whose goal stays ahead turns its direction round."""
    c = controller()
    c.set_goal(GOAL)
    c.step(Pose2D(3.0, 0.0, 0.0))                       # the goal behind: backward
    while c.mode is Mode.BACKWARD:
        c.step(Pose2D(-3.0, 0.0, 0.0))
    return c


def commanded(seen: Seen) -> set[tuple[Mode, Mode]]:
    """A new goal, a cancel, and a stop and its end, from every mode."""
    taken: set[tuple[Mode, Mode]] = set()
    acts = (lambda c: c.set_goal(GOAL), lambda c: c.cancel(),
            lambda c: (c.brake(), c.restart()))
    for snapshot in seen.values():
        for act in acts:
            twin = copy.deepcopy(snapshot)
            twin.transitions.clear()
            act(twin)
            taken |= twin.transitions
    return taken


def test_every_transition_of_the_table_is_taken() -> None:
    starting = controller()
    starting.set_goal(GOAL)                    # starting hands over at the next pose
    seen: Seen = {Mode.IDLE: controller(), Mode.STARTING: starting}
    drives = drive_corpus(seen) + escapes(seen) + [remark_4(), flipped()] + [
        settled_then(moved) for moved in (Pose2D(0.0, 0.0, 0.03),            # a turn
                                          Pose2D(0.0, 0.05, 0.0),             # face it first
                                          Pose2D(0.0, 0.05, -0.5 * math.pi))]  # facing it
    taken = set().union(*(c.transitions for c in drives)) | commanded(seen)
    assert set(seen) == set(TRANSITIONS)
    assert ALL - taken == set(), 'never taken'
    assert taken <= ALL


def test_the_progress_checker_gives_a_drive_up_after_its_timeout() -> None:
    checker = ProgressChecker()
    checker.reset(2.0)
    assert not checker.stuck(1.7, 0.125, 0.5)        # under 90 % of 2.0: progress
    assert [checker.stuck(1.7, 0.125, 0.5) for _ in range(4)] == [False] * 3 + [True]
    assert not checker.stuck(1.5, 0.125, 0.5)        # progress again starts it anew


@pytest.mark.parametrize('error, bound, last_call, verdict', [
    (0.010, 0.005, False, GoalVerdict.INSIDE),          # 0.015 <= 0.02
    (0.050, 0.010, False, GoalVerdict.OUTSIDE),         # clearly off: 0.05 > 2 x 0.01
    (0.015, 0.008, False, GoalVerdict.UNDECIDED),       # neither: more fixes decide
    (0.015, 0.008, True, GoalVerdict.OUTSIDE),          # the last call moves
])
def test_the_goal_checker_decides_by_the_bound(error: float, bound: float, last_call: bool,
                                               verdict: GoalVerdict) -> None:
    checker = GoalChecker(0.02, 0.01, sigma_xy=0.0058, sigma_theta=0.00058, least=2,
                          wheel_slip=0.01)
    assert checker.position(error, bound, last_call) is verdict
