#!/usr/bin/env python3
"""What the pose check catches: the smallest jumps and slowest drifts, measured and written down.

    .venv/bin/python benchmarks/pose_envelope.py [--trucks N] [--out docs/pose_envelope.md]

Every figure comes from batches of the supervised Monte Carlo (`sim.montecarlo.run_batch`
with `sim.fix_offset.FixOffset`): `--trucks` trucks with the noise and slip of Section 5.1,
their fixes offset along or across the truck or in heading. A size is *caught* when every truck
of its batch is stopped by the pose check (and none reports `reached`) within `WITHIN` of the
onset; each figure is the smallest size caught, found by bisection between one that is not and
one that is. The trucks:

- at standstill: parked on their goal for 3 s (the check has fused some 20 standing fixes);
- at 1.5 m/s: driving straight at the goal from 12 m, the offset at 4 s;
- a drift at 1.5 m/s: grown in over 5 s from 2 s on (7 m rolled), in m per metre rolled.

It also prints the check's predicted sigma of a single fix in both cases, against which the
issue's "6 sigma" is measured. The page it writes is `docs/pose_envelope.md`.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
import datetime
from pathlib import Path
import sys

import numpy as np

from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.core.pose_check import PoseCheck
from forklift_nav.sim.fix_offset import FixOffset
from forklift_nav.sim.montecarlo import run_batch

ROOT = Path(__file__).resolve().parents[1]
PARKED = ((1.0, 2.0, 0.5), (1.0, 2.0, 0.5))
STRAIGHT = ((-12.0, 0.0, 0.0), (0.0, 0.0, 0.0))
WITHIN = {'jump': 1.0, 'drift': 5.0}       # [s] after the onset
DRIFT_TIME, DRIFT_ROLLED = 5.0, 7.5        # [s] of the ramp, [m] rolled meanwhile at 1.5 m/s


def caught(case: tuple, trucks: int, within: float, **offset: float) -> bool:
    """Every truck stopped by the pose check within `within` s of the onset, none reached."""
    disturb = FixOffset(trucks, **offset)
    result = run_batch([case] * trucks, seed=11, supervised=True, disturb=disturb,
                       duration=20.0)
    latency = result.first_fault_at - disturb.onset
    return bool(np.all(latency <= within) and not result.reached.any() and all(
        f.startswith('pose') for f in result.first_fault))


def smallest(test: Callable[[float], bool], low: float, high: float, steps: int = 9) -> float:
    """The smallest size in [low, high] that `test` catches (bisection; high must be caught)."""
    if not test(high):
        return float('nan')
    for _ in range(steps):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if test(mid) else (mid, high)
    return high


def predicted_sigma(case: tuple, at: float) -> tuple[float, float, float]:
    """The check's sigma of a single fix (along, across, heading) at `at` s of an honest run."""
    seen: list[tuple[float, float, float]] = []
    check = PoseCheck.check

    def spy(self: PoseCheck, *args: object) -> bool:
        ok = check(self, *args)
        seen.append(self.sigma)
        return ok

    PoseCheck.check = spy           # type: ignore[method-assign]
    try:
        run_batch([case], seed=11, supervised=True, duration=at)
    finally:
        PoseCheck.check = check     # type: ignore[method-assign]
    return seen[-1]


# (figure, case, onset [s], kind, field, largest size tried): every figure of the envelope.
FIGURES = (
    ('standstill along [m]', PARKED, 3.0, 'jump', 'along', 0.06),
    ('standstill across [m]', PARKED, 3.0, 'jump', 'across', 0.06),
    ('standstill heading [rad]', PARKED, 3.0, 'jump', 'dtheta', 0.006),
    ('1.5 m/s along [m]', STRAIGHT, 4.0, 'jump', 'along', 0.3),
    ('1.5 m/s across [m]', STRAIGHT, 4.0, 'jump', 'across', 0.3),
    ('1.5 m/s heading [rad]', STRAIGHT, 4.0, 'jump', 'dtheta', 0.05),
    ('drift along [m/m]', STRAIGHT, 2.0, 'drift', 'along', 0.1),
    ('drift across [m/m]', STRAIGHT, 2.0, 'drift', 'across', 0.1),
    ('drift in heading [rad/m]', STRAIGHT, 2.0, 'drift', 'dtheta', 0.02),
)


def measure(trucks: int) -> dict[str, float]:
    """Every figure of the envelope, and the predicted sigmas."""
    figures = {}
    for name, case, at, kind, field, high in FIGURES:
        def test(size: float, case: tuple = case, at: float = at, kind: str = kind,
                 field: str = field) -> bool:
            if kind == 'jump':
                return caught(case, trucks, WITHIN[kind], at=at, **{field: size})
            return caught(case, trucks, WITHIN[kind], at=at, ramp=DRIFT_TIME,
                          **{field: size * DRIFT_ROLLED})
        figures[name] = smallest(test, 0.0, high)
    for name, case, at in (('standstill', PARKED, 3.0), ('1.5 m/s', STRAIGHT, 4.0)):
        for axis, value in zip(('along [m]', 'across [m]', 'heading [rad]'),
                               predicted_sigma(case, at), strict=True):
            figures[f'sigma {name} {axis}'] = value
    return figures


def page(figures: dict[str, float], trucks: int, command: str) -> str:
    """docs/pose_envelope.md."""
    params = CONTROLLER.resolve()
    model = ', '.join(f'`{k}` {params[k]:g}' for k in (
        'pose_noise.sigma_xy', 'pose_noise.sigma_theta', 'pose_check.stamp_jitter',
        'pose_check.wheel_slip', 'pose_check.heading_slip', 'pose_check.slip_angle'))
    rows = '\n'.join(f'| {name} | {value:.4g} |' for name, value in figures.items())
    return f"""# The pose check's envelope (generated)

Made by `{command}` on {datetime.date.today().isoformat()} ({trucks} trucks a batch, the
shipped model: {model}). Do not edit: run it again. How the limits follow from the model is in
[pose_integrity.md](pose_integrity.md).

A size is caught when every truck of its batch is stopped by the pose check, and none reports
`reached`, within {WITHIN['jump']:g} s of a jump's onset or {WITHIN['drift']:g} s of a drift's
(grown in over {DRIFT_TIME:g} s, {DRIFT_ROLLED:g} m rolled at 1.5 m/s). Standstill: parked on
the goal 3 s. At 1.5 m/s: straight at the goal, the jump at 4 s. The sigmas are those the check
predicts for a single fix in the same two cases.

| figure | value |
|---|---|
{rows}
"""


def main() -> int:
    """Measure, print, and write the page."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trucks', type=int, default=20)
    parser.add_argument('--out', type=Path, default=ROOT / 'docs' / 'pose_envelope.md')
    args = parser.parse_args()
    if args.trucks < 1:
        print('pose_envelope: --trucks must be >= 1', file=sys.stderr)
        return 2
    figures = measure(args.trucks)
    for name, value in figures.items():
        print(f'{name:32s} {value:.4g}')
    command = '.venv/bin/python benchmarks/pose_envelope.py' + (
        f' --trucks {args.trucks}' if args.trucks != 20 else '')
    args.out.write_text(page(figures, args.trucks, command))
    print(f'pose_envelope: wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
