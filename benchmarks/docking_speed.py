#!/usr/bin/env python3
"""How fast the controller docks, against the graceful baseline and a physical lower bound.

    .venv/bin/python benchmarks/docking_speed.py [--cases 200] [--seed 22] [--json]

The figures of the controller issue (v3), measured and reported, never asserted:
- a set of `--cases` start/goal pairs (start anywhere within 6 m of the origin, goal within
  2 m, any headings; Section 5.1 noise and slip), ours (`robust`) and `graceful` side by side
  in `sim.montecarlo.run_batch`, judged on the TRUE pose at 0.02 m / 0.01 rad
  (`time_to_within_tolerance`): how many each docks, the median over the cases both dock of
  t_ours / t_graceful (target <= 0.85), and the median and p90 of t / LB (target median <= 2.2);
- LB = max(the straight line's time at |v| <= v_max, |dv/dt| <= a_max; |heading change| /
  (v_max / l)), l the wheelbase;
- ours at 0.005 m / 0.002 rad: how many, and its median `time_to_reached` against the median at
  0.02 / 0.01 (target ratio <= 1.3);
- everyday moves (`sim.scenario.run_scenario`, seed 0): 1 m straight back (target 1.5 x its
  bound), a turn in place by pi (1.2 x the wheel's swing plus v's trapezoid over the wheel's
  path pi l), 5 cm sideways (8 s), each `time_to_reached` against its bound.
"""
from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.sim.montecarlo import Case, run_batch
from forklift_nav.sim.scenario import run_scenario

START_RADIUS, GOAL_RADIUS = 6.0, 2.0     # [m]
TIGHT = {'xy_tolerance': 0.005, 'yaw_tolerance': 0.002}


def cases(n: int, seed: int) -> list[Case]:
    """N pairs: positions uniform in discs of START_RADIUS and GOAL_RADIUS, any headings."""
    rng = np.random.default_rng(seed)

    def point(radius: float) -> tuple[float, float]:
        r, bearing = radius * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        return r * math.cos(bearing), r * math.sin(bearing)

    drawn = []
    for _ in range(n):
        (sx, sy), (gx, gy) = point(START_RADIUS), point(GOAL_RADIUS)
        st, gt = rng.uniform(-math.pi, math.pi, 2)
        drawn.append(((sx, sy, float(st)), (gx, gy, float(gt))))
    return drawn


def trapezoid(distance: float, v_max: float, a_max: float) -> float:
    """[s] to cover `distance` from standstill to standstill at |v| <= v_max, |a| <= a_max."""
    if distance * a_max <= v_max ** 2:            # a triangle: v_max is never reached
        return 2.0 * math.sqrt(distance / a_max)
    return distance / v_max + v_max / a_max


def lower_bound(case: Case, v_max: float, a_max: float, wheelbase: float) -> float:
    """LB of the issue: the straight line's time, or the turn's at the wheel's top speed."""
    (sx, sy, st), (gx, gy, gt) = case
    turn = abs(math.remainder(gt - st, 2 * math.pi))
    return max(trapezoid(math.hypot(gx - sx, gy - sy), v_max, a_max),
               turn / (v_max / wheelbase))


def everyday(v_max: float, a_max: float, wheelbase: float, rate_max: float) -> dict[str, Any]:
    """The three everyday moves to the origin: time_to_reached, its bound and the target."""
    swing = (math.pi / 2) / rate_max
    moves = {'1 m straight back': ((1.0, 0.0, 0.0), trapezoid(1.0, v_max, a_max), 1.5),
             'turn in place by pi': ((0.0, 0.0, math.pi),
                                     swing + trapezoid(math.pi * wheelbase, v_max, a_max), 1.2),
             '5 cm sideways': ((0.0, 0.05, 0.0), 8.0, 1.0)}
    found = {}
    for name, (start, bound, factor) in moves.items():
        result = run_scenario(start, (0.0, 0.0, 0.0), duration=60.0)
        found[name] = {'time_to_reached': result.time_to_reached, 'bound': bound,
                       'target': factor * bound, 'mode_times': result.mode_times}
    return found


def measure(n: int, seed: int) -> dict[str, Any]:
    """Every figure of the benchmark."""
    params = CONTROLLER.resolve()
    v_max, a_max = params['limits.v_max'], params['limits.a_max']
    wheelbase, rate_max = params['truck.wheelbase'], params['limits.delta_rate_max']
    drawn = cases(n, seed)
    bounds = np.array([lower_bound(c, v_max, a_max, wheelbase) for c in drawn])
    ours = run_batch(drawn, law='robust', seed=seed)
    graceful = run_batch(drawn, law='graceful', seed=seed)
    tight = run_batch(drawn, law='robust', seed=seed, **TIGHT)
    t_ours, t_graceful = ours.time_to_within_tolerance, graceful.time_to_within_tolerance
    common = ~np.isnan(t_ours) & ~np.isnan(t_graceful)
    over_bound = t_ours[~np.isnan(t_ours)] / bounds[~np.isnan(t_ours)]
    reached, reached_tight = ours.time_to_reached, tight.time_to_reached
    return {
        'cases': n, 'seed': seed,
        'ours_docked': int(np.count_nonzero(~np.isnan(t_ours))),
        'graceful_docked': int(np.count_nonzero(~np.isnan(t_graceful))),
        'common': int(np.count_nonzero(common)),
        'median_ours_over_graceful': float(np.median(t_ours[common] / t_graceful[common])),
        'median_over_bound': float(np.median(over_bound)),
        'p90_over_bound': float(np.percentile(over_bound, 90)),
        'graceful_median_over_bound': float(np.nanmedian(t_graceful / bounds)),
        'tight_docked': int(np.count_nonzero(~np.isnan(tight.time_to_within_tolerance))),
        'tight_reached': int(np.count_nonzero(~np.isnan(reached_tight))),
        'median_time_to_reached': float(np.nanmedian(reached)),
        'tight_median_time_to_reached': float(np.nanmedian(reached_tight)),
        'everyday': everyday(v_max, a_max, wheelbase, rate_max)}


def main() -> int:
    """Measure and print, as text or JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--cases', type=int, default=200)
    parser.add_argument('--seed', type=int, default=22)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    r = measure(args.cases, args.seed)
    if args.json:
        print(json.dumps(r))
        return 0
    print(f"{r['cases']} pairs (seed {r['seed']}), true pose within 0.02 m / 0.01 rad: ours "
          f"{r['ours_docked']}, graceful {r['graceful_docked']} ({r['common']} both)")
    print(f"  median t_ours / t_graceful  {r['median_ours_over_graceful']:.2f}  "
          '(target <= 0.85)')
    print(f"  t / LB: median {r['median_over_bound']:.2f}, p90 {r['p90_over_bound']:.2f}  "
          f"(target median <= 2.2; graceful's median {r['graceful_median_over_bound']:.2f})")
    ratio = r['tight_median_time_to_reached'] / r['median_time_to_reached']
    print(f"  at 0.005 m / 0.002 rad: {r['tight_reached']} reached, median time_to_reached "
          f"{r['tight_median_time_to_reached']:.1f} s against {r['median_time_to_reached']:.1f}"
          f" s: {ratio:.2f} x  (target: {r['cases']}, <= 1.3 x)")
    for name, move in r['everyday'].items():
        t = move['time_to_reached']
        shown = 'never' if t is None else f'{t:.2f} s'
        print(f"  {name:20s} {shown:>8s}, bound {move['bound']:.2f} s, target "
              f"{move['target']:.2f} s")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
