"""The docking figures of the controller: ours against the peers and a physical lower bound.

Measured by benchmarks/docking_speed.py and reported in docs/results.md by
scripts/reproduce_paper.py, never asserted:
- `cases`: start/goal pairs (start within START_RADIUS of the origin, goal within
  GOAL_RADIUS, any headings; Section 5.1 noise and slip), ours (`robust`), the Nav2 graceful
  law and the Nav2 docking server (`sim.baselines`) side by side in `sim.montecarlo.run_batch`,
  judged on the TRUE pose at 0.02 m / 0.01 rad (`time_to_within_tolerance`);
- `lower_bound`: LB = max(the straight line's time at |v| <= v_max, |dv/dt| <= a_max;
  |heading change| / (v_max / l)), l the wheelbase;
- ours at TIGHT (0.005 m / 0.002 rad): how many, and the median `time_to_reached`;
- the pallet entry (`core.entry`) of ENTRY_LENGTH: how many stay within the tolerances over
  the whole entry on the TRUE pose, and what the entry costs against none;
- `everyday`: three moves (`sim.scenario.run_scenario`, seed 0) against their bounds.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from forklift_nav.core.limits import travel_time
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.sim.montecarlo import BatchResult, Case, run_batch
from forklift_nav.sim.scenario import run_scenario

__all__ = ['ENTRY_LENGTH', 'TIGHT', 'cases', 'entry_batch', 'everyday', 'lower_bound', 'measure']

START_RADIUS, GOAL_RADIUS = 6.0, 2.0     # [m]
TIGHT: dict[str, Any] = {'xy_tolerance': 0.005, 'yaw_tolerance': 0.002}
ENTRY_LENGTH = 1.2                       # [m] a fork's length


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


def lower_bound(case: Case, v_max: float, a_max: float, wheelbase: float) -> float:
    """LB: the straight line's time, or the turn's at the wheel's top speed."""
    (sx, sy, st), (gx, gy, gt) = case
    turn = abs(math.remainder(gt - st, 2 * math.pi))
    return max(travel_time(math.hypot(gx - sx, gy - sy), v_max, a_max),
               turn / (v_max / wheelbase))


def everyday(v_max: float, a_max: float, wheelbase: float, rate_max: float) -> dict[str, Any]:
    """Three moves to the origin: time_to_reached, its bound and the target.

    1 m straight back (1.5 x its trapezoid), a turn in place by pi (1.2 x the wheel's swing
    plus v's trapezoid over the wheel's path pi l), 5 cm sideways (under 8 s).
    """
    swing = (math.pi / 2) / rate_max
    moves = {'1 m straight back': ((1.0, 0.0, 0.0), travel_time(1.0, v_max, a_max), 1.5),
             'turn in place by pi': ((0.0, 0.0, math.pi),
                                     swing + travel_time(math.pi * wheelbase, v_max, a_max), 1.2),
             '5 cm sideways': ((0.0, 0.05, 0.0), 8.0, 1.0)}
    found = {}
    for name, (start, bound, factor) in moves.items():
        result = run_scenario(start, (0.0, 0.0, 0.0), duration=60.0)
        found[name] = {'time_to_reached': result.time_to_reached, 'bound': bound,
                       'target': factor * bound, 'mode_times': result.mode_times}
    return found


def entry_batch(drawn: list[Case], seed: int) -> BatchResult:
    """Ours on `drawn` with a pallet entry of ENTRY_LENGTH."""
    return run_batch(drawn, law='robust', seed=seed, entry_length=ENTRY_LENGTH)


def _count(times: np.ndarray) -> int:
    return int(np.count_nonzero(~np.isnan(times)))


def measure(n: int, seed: int, entry: BatchResult | None = None) -> dict[str, Any]:
    """Every figure, as a dict that `json.dumps` takes.

    `entry`: `entry_batch` of the same pairs and seed, if the caller has run it already.
    """
    params = CONTROLLER.resolve()
    v_max, a_max, wheelbase, rate_max, xy_tol, yaw_tol = (
        float(params[name]) for name in ('limits.v_max', 'limits.a_max', 'truck.wheelbase',
                                         'limits.delta_rate_max', 'xy_tolerance',
                                         'yaw_tolerance'))
    drawn = cases(n, seed)
    bounds = np.array([lower_bound(c, v_max, a_max, wheelbase) for c in drawn])
    ours = run_batch(drawn, law='robust', seed=seed)
    graceful = run_batch(drawn, law='graceful', seed=seed)
    docking = run_batch(drawn, law='docking', seed=seed)
    tight = run_batch(drawn, law='robust', seed=seed, **TIGHT)
    entry = entry_batch(drawn, seed) if entry is None else entry
    t_ours, t_graceful = ours.time_to_within_tolerance, graceful.time_to_within_tolerance
    common = ~np.isnan(t_ours) & ~np.isnan(t_graceful)
    over_bound = t_ours[~np.isnan(t_ours)] / bounds[~np.isnan(t_ours)]
    reached, reached_tight = ours.time_to_reached, tight.time_to_reached
    kept = (entry.within_tolerance & (entry.entry_lateral <= xy_tol)
            & (entry.entry_heading <= yaw_tol))
    return {
        'cases': n, 'seed': seed,
        'ours_docked': _count(t_ours), 'graceful_docked': _count(t_graceful),
        'common': int(np.count_nonzero(common)),
        'median_ours_over_graceful': float(np.median(t_ours[common] / t_graceful[common])),
        'median_over_bound': float(np.median(over_bound)),
        'p90_over_bound': float(np.percentile(over_bound, 90)),
        'graceful_median_over_bound': float(np.nanmedian(t_graceful / bounds)),
        'docking_reached': _count(docking.time_to_reached),
        'docking_docked': _count(docking.time_to_within_tolerance),
        'docking_median_time_to_reached': float(np.nanmedian(docking.time_to_reached)),
        'docking_median_yaw_error': float(np.median(docking.final_yaw_error)),
        'tight_docked': _count(tight.time_to_within_tolerance),
        'tight_reached': _count(reached_tight),
        'median_time_to_reached': float(np.nanmedian(reached)),
        'tight_median_time_to_reached': float(np.nanmedian(reached_tight)),
        'entry_length': ENTRY_LENGTH,
        'entry_kept': int(np.count_nonzero(kept)),
        'entry_reached': _count(entry.time_to_reached),
        'entry_max_lateral': float(np.nanmax(entry.entry_lateral)),
        'entry_max_heading': float(np.nanmax(entry.entry_heading)),
        'entry_median_time_to_reached': float(np.nanmedian(entry.time_to_reached)),
        'entry_median_cost': float(np.nanmedian(entry.time_to_reached - reached)),
        'everyday': everyday(v_max, a_max, wheelbase, rate_max)}
