#!/usr/bin/env python3
"""Regenerate docs/results.md and docs/figures/*.png: the paper's numbers beside ours.

    .venv/bin/python scripts/reproduce_paper.py [--seeds 20] [--cases 200] [--out docs]

Three set-ups of the same plant (Section 5.1 values, noise and slip on):
- "paper's laws": the laws of Section 3 alone (no final approach, alpha' not saturated), on
  a truck without speed, acceleration or steering-rate limits, as the paper simulates;
- "ours, paper's truck": our whole controller on that same unlimited truck;
- "ours, real truck": our whole controller within the limits of config/forklift_nav.yaml.
Single runs use seed 0; "over N seeds" gives the median and the worst of N noise seeds.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import math
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from forklift_nav.sim.montecarlo import random_cases, run_batch
from forklift_nav.sim.scenario import run_scenario, ScenarioResult
from forklift_nav.tools.plots import plot_runs

XY_TOL, YAW_TOL = 0.02, 0.01
# The paper's simulated truck has no speed or acceleration limit. Our controller still plans the
# steering at 8 rad/s, a ramp that the PLC's PD of Section 5.1 follows within milliseconds.
UNLIMITED_TRUCK = {'limits.v_max': 10.0, 'limits.a_max': 1000.0, 'limits.delta_rate_max': 8.0}
# The laws alone: no final approach, no progress watchdog, alpha' as printed.
LAWS_ALONE = {'final_radius': 0.0, 'progress_timeout': 1e9, 'phi_max': 1e9}
PAPERS_LAWS = {**UNLIMITED_TRUCK, 'limits.delta_rate_max': 1000.0,
               'limits.steering_error_max': 0.5 * math.pi - 1e-6, **LAWS_ALONE}
SETUPS = {"paper's laws": PAPERS_LAWS, "ours, paper's truck": UNLIMITED_TRUCK,
          'ours, real truck': {}}


def settled_time(result: ScenarioResult) -> float | None:
    """When the true pose entered the tolerance for the last time (None if it ends outside)."""
    trace = result.trace
    gx, gy, gt = result.goal
    inside = [math.hypot(x - gx, y - gy) <= XY_TOL
              and abs(math.remainder(gt - th, 2 * math.pi)) <= YAW_TOL
              for x, y, th in trace.true_pose]
    if not inside[-1]:
        return None
    k = len(inside) - 1
    while k > 0 and inside[k - 1]:
        k -= 1
    return trace.t[k]


def fmt_pose(pose: Sequence[float]) -> str:
    """A pose as text, each coordinate to 3 decimals."""
    return '(' + ', '.join(f'{a:.3f}' for a in pose) + ')'


def fmt_time(t: float | None) -> str:
    """A time in seconds as text, or 'never' for None."""
    return 'never' if t is None else f'{t:.1f} s'


def scenario_rows(name: str, start: tuple, at: float, paper: str, seeds: int,
                  laws: Sequence[str], **gains: Any) -> tuple[list[str], dict[str, Any]]:
    """Table rows of one paper scenario: the pose at the paper's time, and when it settles."""
    rows, runs = [], {}
    for setup, overrides in SETUPS.items():
        for law in laws:
            label = f'{setup}, {law}'
            results = [run_scenario(start, (0.0, 0.0, 0.0), law=law, seed=s, record=True,
                                    duration=60.0, **gains, **overrides) for s in range(seeds)]
            runs[label] = results[0]
            at_t = [r.pose_at(at) for r in results]
            rho_at = [math.hypot(p[0], p[1]) for p in at_t]
            yaw_at = [abs(math.remainder(p[2], 2 * math.pi)) for p in at_t]
            settled = [settled_time(r) for r in results]
            done = [t for t in settled if t is not None]
            rows.append(
                f'| {name} | {label} | {fmt_pose(at_t[0])} | '
                f'{np.median(rho_at):.3f} / {max(rho_at):.3f} m, '
                f'{np.median(yaw_at):.3f} / {max(yaw_at):.3f} rad | '
                f'{len(done)}/{seeds}, median {fmt_time(np.median(done) if done else None)} | '
                f'{np.median([r.final_xy_error for r in results]):.3f} m, '
                f'{np.median([r.final_yaw_error for r in results]):.4f} rad |')
    rows.insert(0, f'| {name} | **paper** | {paper} | | | |')
    return rows, runs


def monte_carlo(cases: int) -> list[str]:
    """One row per controller over the same random start/goal pairs."""
    pairs = random_cases(cases, seed=2026)
    rows = []
    for label, law, overrides in [('ours, robust', 'robust', {}),
                                  ('ours, nominal', 'nominal', {}),
                                  ("paper's robust law alone, real truck limits", 'robust',
                                   LAWS_ALONE),
                                  ('ours, robust, alpha\' not saturated', 'robust',
                                   {'phi_max': 1e9}),
                                  ('Nav2 graceful law', 'graceful', {}),
                                  ('Astolfi / Corke driveconfig', 'astolfi', {})]:
        t0 = time.perf_counter()
        result = run_batch(pairs, law=law, seed=7, **overrides)
        wall = time.perf_counter() - t0
        ok = result.reached(XY_TOL, YAW_TOL)
        times = result.time_to_goal[ok]
        rows.append(
            f'| {label} | {ok.sum()}/{cases} ({100 * ok.mean():.1f} %) | '
            + (f'{np.median(times):.1f} / {np.percentile(times, 95):.1f} s | ' if ok.any()
               else '- | ')
            + f'{np.median(result.path_length):.2f} / '
            f'{np.percentile(result.path_length, 95):.2f} m | '
            f'{np.median(result.direction_switches):.0f} / '
            f'{np.percentile(result.direction_switches, 95):.0f} | {wall:.1f} s |')
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Regenerate results.md and the figures under `--out`, and print the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=20)
    parser.add_argument('--cases', type=int, default=200)
    parser.add_argument('--out', type=Path, default=Path(__file__).resolve().parents[1] / 'docs')
    args = parser.parse_args(argv)
    figures = args.out / 'figures'
    figures.mkdir(parents=True, exist_ok=True)

    header = ['| scenario | controller | pose at the paper\'s time (seed 0) | '
              f'distance, heading error then: median / worst of {args.seeds} seeds | '
              'settled within 0.02 m, 0.01 rad | final error at 60 s (median) |',
              '|---|---|---|---|---|---|']
    table = list(header)
    specs = [
        ('Figs. 6-9, (3, 3, 0) at 8 s', (3.0, 3.0, 0.0), 8.0,
         'nominal (0.110, -0.010, 0.012), robust (0.013, -0.010, 0.000)',
         ('nominal', 'robust'), {'k_v1': 0.5, 'epsilon': 0.005}, 'fig06_09'),
        ('Figs. 10-13, (0, 0, pi/2) at 6 s', (0.0, 0.0, 0.5 * math.pi), 6.0,
         'robust (0.010, 0.000, 0.002)', ('robust',), {'k_v1': 0.5, 'epsilon': 0.005},
         'fig10_13'),
        ('Sec. 6 fwd, (-5.55, 1.58, -0.71) at 49.5 s', (-5.55, 1.58, -0.71), 49.5,
         'real truck stopped at (-0.16, 0.01, 0.00) after 49.5 s', ('robust',),
         {'k_v1': 0.3, 'epsilon': 0.01}, 'fig14_17'),
        ('Sec. 6 bwd, (4.75, -1.3, -0.16) at 35 s', (4.75, -1.3, -0.16), 35.0,
         'real truck stopped at (0.20, 0.01, -0.02) after 35 s', ('robust',),
         {'k_v1': 0.3, 'epsilon': 0.01}, 'fig18_21'),
    ]
    for name, start, at, paper, laws, gains, figure in specs:
        rows, runs = scenario_rows(name, start, at, paper, args.seeds, laws, **gains)
        table += rows
        plot_runs(list(runs.values()), figures / f'{figure}.png', labels=list(runs),
                  title=f'{name} (seed 0)')
        print(f'{name}: done', file=sys.stderr)

    mc = ['| controller | reached (true pose within 0.02 m and 0.01 rad at 60 s) | '
          'time to goal median / p95 | path length median / p95 | '
          'direction switches median / p95 | wall time |', '|---|---|---|---|---|---|']
    mc += monte_carlo(args.cases)
    text = '\n'.join([
        '# Results: the paper reproduced, then beaten',
        '',
        'Generated by `.venv/bin/python scripts/reproduce_paper.py` '
        f'(--seeds {args.seeds} --cases {args.cases}); do not edit by hand.',
        'Plant: Section 5.1 values (config/forklift_nav.yaml), uniform pose noise of 0.01 m and '
        '0.001 rad, slip angle -0.1 sgn(dtheta/dt), PLC loop at 100 Hz, outer loop at 10 Hz.',
        '',
        "- *paper's laws*: Section 3's laws alone (misprints corrected, alpha' not "
        'saturated, no final approach, no progress watchdog) on a truck with no speed, '
        'acceleration or steering-rate limits, as the paper simulates it.',
        "- *ours, paper's truck*: our whole controller on that same truck (planning the "
        'steering at 8 rad/s, which the PLC\'s PD follows within milliseconds).',
        '- *ours, real truck*: our whole controller within |v| <= 1.5 m/s, |dv/dt| <= 1 m/s^2, '
        '|d delta/dt| <= 1.5 rad/s.',
        '',
        *table,
        '',
        f'## Monte Carlo: {args.cases} random start/goal pairs',
        '',
        'Starts and goals uniform in a 10 m x 10 m square with any headings, noise and slip on, '
        '60 s each, the real truck\'s limits for every controller (the peers\' laws are '
        'reimplemented from docs/baselines.md and run through the same limiter).',
        '',
        *mc,
        '',
        'Figures (seed 0): `figures/fig06_09.png`, `figures/fig10_13.png`, '
        '`figures/fig14_17.png`, `figures/fig18_21.png`.',
        ''])
    (args.out / 'results.md').write_text(text)
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
