#!/usr/bin/env python3
"""How fast the controller docks, against the peers and a physical lower bound.

    .venv/bin/python benchmarks/docking_speed.py [--cases 200] [--seed 22] [--json]

The figures of `forklift_nav.sim.docking_speed`, measured and printed against the controller
issue's targets, never asserted: ours / graceful <= 0.85 (median over the cases both dock), t /
LB median <= 2.2, at 0.005 m / 0.002 rad all reached within 1.3 x the median time at 0.02 /
0.01, a pallet entry of 1.2 m within the tolerances the whole way for all, and the everyday
moves each within its target.
"""
from __future__ import annotations

import argparse
import json

from forklift_nav.sim.docking_speed import measure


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
    n = r['cases']
    print(f"{n} pairs (seed {r['seed']}), true pose within 0.02 m / 0.01 rad: ours "
          f"{r['ours_docked']}, graceful {r['graceful_docked']} ({r['common']} both), Nav2 "
          f"docking {r['docking_docked']} (docked by its own rule {r['docking_reached']}, "
          f"median heading error {r['docking_median_yaw_error']:.3f} rad)")
    print(f"  median t_ours / t_graceful  {r['median_ours_over_graceful']:.2f}  "
          '(target <= 0.85)')
    print(f"  t / LB: median {r['median_over_bound']:.2f}, p90 {r['p90_over_bound']:.2f}  "
          f"(target median <= 2.2; graceful's median {r['graceful_median_over_bound']:.2f})")
    ratio = r['tight_median_time_to_reached'] / r['median_time_to_reached']
    print(f"  at 0.005 m / 0.002 rad: {r['tight_reached']} reached, median time_to_reached "
          f"{r['tight_median_time_to_reached']:.1f} s against {r['median_time_to_reached']:.1f}"
          f" s: {ratio:.2f} x  (target: {n}, <= 1.3 x)")
    print(f"  pallet entry of {r['entry_length']:g} m: {r['entry_kept']} within the tolerances "
          f"the whole way (target {n}); largest lateral {r['entry_max_lateral']:.4f} m, heading "
          f"{r['entry_max_heading']:.4f} rad; median time_to_reached "
          f"{r['entry_median_time_to_reached']:.1f} s, {r['entry_median_cost']:+.1f} s")
    for name, move in r['everyday'].items():
        t = move['time_to_reached']
        shown = 'never' if t is None else f'{t:.2f} s'
        print(f"  {name:20s} {shown:>8s}, bound {move['bound']:.2f} s, target "
              f"{move['target']:.2f} s")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
