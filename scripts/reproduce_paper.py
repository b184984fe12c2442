#!/usr/bin/env python3
"""Regenerate docs/results.md and docs/figures/*.png: the paper's numbers beside ours.

    .venv/bin/python scripts/reproduce_paper.py [--seeds 20] [--cases 200] [--out docs]

Three set-ups of the same plant (Section 5.1 values, slip on):
- "paper's laws": the laws of Section 3 alone (no final approach, alpha' not saturated), on
  a truck without speed, acceleration or steering-rate limits, as the paper simulates;
- "ours, paper's truck": our whole controller on that same unlimited truck;
- "ours, real truck": our whole controller within the limits of config/forklift_nav.yaml.
Each under both readings of the paper's noise (`sim.plant.NOISE_MODELS`): a fresh draw per
reading, or one constant offset per run. Then the paper's laws under every noise and slip
combination, to show which reading reproduces the paper. Single runs use seed 0; "over N
seeds" gives the median and the worst of N seeds. Times to the goal are `time_to_reached` and
`time_to_within_tolerance` of `sim.scenario`. The figures are drawn from the per-sample runs.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import datetime
import math
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.sim import docking_speed
from forklift_nav.sim.montecarlo import BatchResult, random_cases, run_batch, throughput
from forklift_nav.sim.parameters import NOISE_MODELS
from forklift_nav.sim.scenario import (
    LAWS_ALONE,
    PAPERS_LAWS,
    run_scenario,
    ScenarioResult,
    UNLIMITED_TRUCK,
)
from forklift_nav.tools.plots import entry_figure, paper_figure, save

PARAMS = CONTROLLER.resolve()
TOLERANCE = f"{PARAMS['xy_tolerance']:g} m, {PARAMS['yaw_tolerance']:g} rad"
SETUPS = {"paper's laws": PAPERS_LAWS, "ours, paper's truck": UNLIMITED_TRUCK,
          'ours, real truck': {}}
FIGS_6_9 = {'k_v1': 0.5, 'epsilon': 0.005}    # the gains of Section 5.1
PAPER_AT_8_S = {'nominal': (0.110, -0.010, 0.012), 'robust': (0.013, -0.010, 0.000)}  # Fig. 7
# Noise readings for the paper's-laws grid: name -> keyword arguments of run_scenario.
NOISES = {'per-sample': {'noise_model': 'per-sample'}, 'bias': {'noise_model': 'bias'},
          'none': {'noise': False}}


def fmt_pose(pose: Sequence[float]) -> str:
    """A pose as text, each coordinate to 3 decimals."""
    return '(' + ', '.join(f'{a:.3f}' for a in pose) + ')'


def fmt_time(t: float | None) -> str:
    """A time in seconds as text, or 'never' for None."""
    return 'never' if t is None else f'{t:.1f} s'


def fmt_times(times: Sequence[float | None]) -> str:
    """How many runs have a time, and their median."""
    done = [t for t in times if t is not None]
    return f'{len(done)}/{len(times)}, {fmt_time(np.median(done) if done else None)}'


def heading(pose: Sequence[float]) -> float:
    """|theta| of a pose, wrapped to [0, pi]."""
    return abs(math.remainder(pose[2], 2 * math.pi))


def seed_runs(start: tuple, at: float, seeds: int, **kwargs: Any) -> list[ScenarioResult]:
    """One recorded 60-s run to the origin per seed."""
    return [run_scenario(start, (0.0, 0.0, 0.0), seed=s, record=True, duration=60.0, **kwargs)
            for s in range(seeds)]


def scenario_rows(name: str, start: tuple, at: float, paper: str, seeds: int,
                  laws: Sequence[str], **gains: Any) -> tuple[list[str], dict[str, Any]]:
    """Table rows of one paper scenario: the pose at the paper's time, and the goal times."""
    rows, runs = [f'| {name} | **paper** | | {paper} | | | | |'], {}
    for noise_model in NOISE_MODELS:
        for setup, overrides in SETUPS.items():
            for law in laws:
                label = f'{setup}, {law}'
                results = seed_runs(start, at, seeds, law=law, noise_model=noise_model,
                                    **gains, **overrides)
                if noise_model == NOISE_MODELS[0]:
                    runs[label] = results[0]
                at_t = [r.pose_at(at) for r in results]
                rho_at = [math.hypot(p[0], p[1]) for p in at_t]
                yaw_at = [heading(p) for p in at_t]
                rows.append(
                    f'| {name} | {label} | {noise_model} | {fmt_pose(at_t[0])} | '
                    f'{np.median(rho_at):.3f} / {max(rho_at):.3f} m, '
                    f'{np.median(yaw_at):.3f} / {max(yaw_at):.3f} rad | '
                    f'{fmt_times([r.time_to_within_tolerance for r in results])} | '
                    f'{fmt_times([r.time_to_reached for r in results])} | '
                    f'{np.median([r.final_xy_error for r in results]):.3f} m, '
                    f'{np.median([r.final_yaw_error for r in results]):.4f} rad |')
    return rows, runs


def readings_rows(seeds: int) -> tuple[list[str], dict[tuple[str, bool, str], tuple]]:
    """The paper's laws on Figs. 6-9 under every noise reading, with and without the slip.

    Also gives, per (noise, slip, law), how far the pose at 8 s is off the paper's (median).
    """
    rows, offs = [], {}
    for noise, noise_kwargs in NOISES.items():
        for slip in (True, False):
            for law in ('nominal', 'robust'):
                results = seed_runs((3.0, 3.0, 0.0), 8.0, seeds if noise != 'none' else 1,
                                    law=law, slip=slip, **noise_kwargs, **FIGS_6_9,
                                    **PAPERS_LAWS)
                at_8 = [r.pose_at(8.0) for r in results]
                off = np.abs(np.array(at_8) - PAPER_AT_8_S[law])
                offs[noise, slip, law] = (np.median(off[:, :2].max(axis=1)),
                                          np.median(off[:, 2]))
                rows.append(
                    f"| {noise} | {'on' if slip else 'off'} | {law} | {fmt_pose(at_8[0])} | "
                    f'{np.median([math.hypot(p[0], p[1]) for p in at_8]):.3f} m, '
                    f'{np.median([heading(p) for p in at_8]):.3f} rad | '
                    f'{offs[noise, slip, law][0]:.3f} m, {offs[noise, slip, law][1]:.3f} rad | '
                    f'{fmt_pose(results[0].final_pose)} | '
                    f'{fmt_times([r.time_to_within_tolerance for r in results])} |')
    return rows, offs


def monte_carlo(cases: int) -> tuple[list[str], dict[tuple[str, str], BatchResult]]:
    """One row per controller and noise reading over the same random start/goal pairs.

    Also the batches, by (law, noise model), of the rows without overrides.
    """
    pairs = random_cases(cases, seed=2026)
    rows, batches = [], {}
    for label, law, overrides in [('ours, robust', 'robust', {}),
                                  ('ours, nominal', 'nominal', {}),
                                  ("paper's robust law alone, real truck limits", 'robust',
                                   {**LAWS_ALONE, **FIGS_6_9}),
                                  ('ours, robust, alpha\' not saturated', 'robust',
                                   {'phi_max': 1e9}),
                                  ('Nav2 graceful law', 'graceful', {}),
                                  ('Nav2 docking server', 'docking', {}),
                                  ('Astolfi / Corke driveconfig', 'astolfi', {})]:
        for noise_model in NOISE_MODELS:
            t0 = time.perf_counter()
            result = run_batch(pairs, law=law, seed=7, noise_model=noise_model, **overrides)
            wall = time.perf_counter() - t0
            if not overrides:
                batches[law, noise_model] = result
            ok = result.within_tolerance
            rows.append(
                f'| {label} | {noise_model} | {ok.sum()}/{cases} ({100 * ok.mean():.1f} %) | '
                f'{_spread(result.time_to_within_tolerance)} | '
                f'{int(result.reached.sum())}/{cases}, {_spread(result.time_to_reached)} | '
                f'{np.median(result.path_length):.2f} / '
                f'{np.percentile(result.path_length, 95):.2f} m | '
                f'{np.median(result.direction_switches):.0f} / '
                f'{np.percentile(result.direction_switches, 95):.0f} | {wall:.1f} s |')
    return rows, batches


def docking_targets(cases: int, batches: dict[tuple[str, str], BatchResult],
                    seeds: int = 10) -> list[str]:
    """The controller v2 figures: docking precision, speed against Nav2's law, the paper's.

    `batches` are `monte_carlo`'s, over the same pairs. Each line gives the figure, what it
    must reach, and what it is here.
    """
    pairs = random_cases(cases, seed=2026)
    tight = run_batch(pairs, seed=7, xy_tolerance=0.005, yaw_tolerance=0.002)
    ours, graceful = batches['robust', 'per-sample'], batches['graceful', 'per-sample']
    a, b = ours.time_to_within_tolerance, graceful.time_to_within_tolerance
    both = ~np.isnan(a) & ~np.isnan(b)
    speed = throughput()
    lines = [
        f'- Monte Carlo, 0.005 m / 0.002 rad: {int(tight.within_tolerance.sum())}/{cases} '
        f'within (target all), time_to_within_tolerance median '
        f'{np.nanmedian(tight.time_to_within_tolerance):.1f} s, worst final error '
        f'{tight.final_xy_error.max():.4f} m / {tight.final_yaw_error.max():.4f} rad.',
        f'- Monte Carlo, {TOLERANCE}: {int(ours.within_tolerance.sum())}/{cases} within, '
        f'time_to_within_tolerance median {np.nanmedian(a):.1f} s (target <= 16.4 s).',
        f'- Against the Nav2 graceful law on the {int(both.sum())} cases both reach: median of '
        f't_ours / t_graceful {np.median(a[both] / b[both]):.2f} (target <= 1.0; '
        f'{np.median(a[both]):.1f} s against {np.median(b[both]):.1f} s).',
        f'- Batch speed, 500 trucks: {speed:.0f} simulated truck-seconds per second, the best '
        'of 3 runs (target >= 20 000; `benchmarks/core_speed.py` measures it too).']
    stop = {'xy_tolerance': 0.01, 'yaw_tolerance': 0.002}
    for label, law, overrides, start, at, target in (
            ("Figs. 6-9 on the paper's truck", 'robust', UNLIMITED_TRUCK, (3.0, 3.0, 0.0), 8.0,
             (0.0164, 0.005)),
            ("Figs. 6-9 on the paper's truck", 'nominal', UNLIMITED_TRUCK, (3.0, 3.0, 0.0), 8.0,
             (0.0164, 0.005)),
            ("Figs. 10-13 on the real truck", 'robust', {}, (0.0, 0.0, 0.5 * math.pi), 6.0,
             (0.010, 0.002))):
        at_t = [r.pose_at(at) for r in seed_runs(start, at, seeds, law=law, **FIGS_6_9, **stop,
                                                  **overrides)]
        lines.append(f'- {label}, {law}, stop tolerances 0.01 m / 0.002 rad, at {at:g} s: '
                     f'{np.median([math.hypot(p[0], p[1]) for p in at_t]):.4f} m, '
                     f'{np.median([heading(p) for p in at_t]):.4f} rad (median of {seeds} seeds; '
                     f'target {target[0]} m, {target[1]} rad).')
    for label, start, at in (('forward', (-5.55, 1.58, -0.71), 49.5),
                             ('backward', (4.75, -1.3, -0.16), 35.0)):
        at_t = [r.pose_at(at) for r in seed_runs(start, at, seeds, k_v1=0.3, epsilon=0.01,
                                                  xy_tolerance=0.01, yaw_tolerance=0.005)]
        inside = sum(math.hypot(p[0], p[1]) <= 0.02 and heading(p) <= 0.01 for p in at_t)
        lines.append(f'- Section 6 {label}, k_v1 = 0.3, epsilon = 0.01, stop tolerances '
                     f'0.01 m / 0.005 rad: {inside}/{seeds} seeds within 0.02 m / 0.01 rad at '
                     f'{at:g} s (target all).')
    return lines


def docking_speed_lines(cases: int, figures: Path) -> list[str]:
    """The controller v3 figures (`sim.docking_speed`), each with its target; the entry plot."""
    seed = 22
    entry = docking_speed.entry_batch(docking_speed.cases(cases, seed), seed)
    r = docking_speed.measure(cases, seed, entry)
    save(entry_figure(entry, docking_speed.ENTRY_LENGTH, PARAMS['xy_tolerance']),
         figures / 'pallet_entry.png')
    n, ratio = r['cases'], r['tight_median_time_to_reached'] / r['median_time_to_reached']
    lines = [
        f"- Within {TOLERANCE} by the true pose: ours {r['ours_docked']}/{n} (target all), "
        f"the Nav2 graceful law {r['graceful_docked']}/{n}, the Nav2 docking server "
        f"{r['docking_docked']}/{n} (docked by its own rule {r['docking_reached']}/{n} in a "
        f"median {r['docking_median_time_to_reached']:.1f} s, but it never turns to the "
        f"heading: median heading error {r['docking_median_yaw_error']:.3f} rad).",
        f"- Median t_ours / t_graceful over the {r['common']} cases both dock: "
        f"{r['median_ours_over_graceful']:.2f} (target <= 0.85).",
        f"- t / LB: median {r['median_over_bound']:.2f}, p90 {r['p90_over_bound']:.2f} "
        "(target median <= 2.2; the graceful law's median "
        f"{r['graceful_median_over_bound']:.2f}).",
        f"- At 0.005 m / 0.002 rad: {r['tight_reached']}/{n} reached, "
        f"{r['tight_docked']}/{n} within by the true pose; median time_to_reached "
        f"{r['tight_median_time_to_reached']:.1f} s against {r['median_time_to_reached']:.1f} s "
        f'at {TOLERANCE}: {ratio:.2f} x (target all, <= 1.3 x).',
        f"- Pallet entry of {r['entry_length']:g} m: {r['entry_kept']}/{n} within {TOLERANCE} "
        f"the whole way in and at the end (target all); the largest lateral offset "
        f"{r['entry_max_lateral']:.4f} m, heading error {r['entry_max_heading']:.4f} rad; median "
        f"time_to_reached {r['entry_median_time_to_reached']:.1f} s, "
        f"{r['entry_median_cost']:+.1f} s against no entry (`figures/pallet_entry.png`).",
    ]
    for name, move in r['everyday'].items():
        t = move['time_to_reached']
        lines.append(f"- {name}: {fmt_time(t)} to reached (target {move['target']:.1f} s; "
                     f"its bound {move['bound']:.1f} s).")
    return lines


def _spread(times: np.ndarray) -> str:
    """Median / p95 of the times that are not NaN, or '-'."""
    done = times[~np.isnan(times)]
    return f'{np.median(done):.1f} / {np.percentile(done, 95):.1f} s' if done.size else '-'


def main(argv: Sequence[str] | None = None) -> int:
    """Regenerate results.md and the figures under `--out`, and print the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=20)
    parser.add_argument('--cases', type=int, default=200)
    parser.add_argument('--out', type=Path, default=Path(__file__).resolve().parents[1] / 'docs')
    args = parser.parse_args(argv)
    figures = args.out / 'figures'
    figures.mkdir(parents=True, exist_ok=True)

    table = ['| scenario | controller | noise | pose at the paper\'s time (seed 0) | '
             f'distance, heading error then: median / worst of {args.seeds} seeds | '
             f'time_to_within_tolerance ({TOLERANCE}): runs, median | '
             'time_to_reached: runs, median | final error at 60 s (median) |',
             '|---|---|---|---|---|---|---|---|']
    specs = [
        ('Figs. 6-9, (3, 3, 0) at 8 s', (3.0, 3.0, 0.0), 8.0,
         ', '.join(f'{law} {fmt_pose(pose)}' for law, pose in PAPER_AT_8_S.items()),
         ('nominal', 'robust'), FIGS_6_9, 'fig06_09'),
        ('Figs. 10-13, (0, 0, pi/2) at 6 s', (0.0, 0.0, 0.5 * math.pi), 6.0,
         'robust (0.010, 0.000, 0.002)', ('robust',), FIGS_6_9, 'fig10_13'),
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
        save(paper_figure(list(runs.items()), snapshot=at, paper=paper,
                          title=f'{name} (seed 0, per-sample noise)'), figures / f'{figure}.png')
        print(f'{name}: done', file=sys.stderr)

    readings = ['| noise | slip | law | pose at 8 s (seed 0) | distance, heading error at 8 s '
                f'(median of {args.seeds} seeds) | off the paper\'s pose at 8 s: larger of x, '
                'y; theta (median) | pose at 60 s (seed 0) | '
                'time_to_within_tolerance: runs, median |', '|---|---|---|---|---|---|---|---|']
    rows, offs = readings_rows(args.seeds)
    readings += rows
    robust, nominal = offs['bias', False, 'robust'], offs['bias', False, 'nominal']
    print('noise readings: done', file=sys.stderr)

    mc = ['| controller | noise | within the tolerance at 60 s | time_to_within_tolerance '
          'median / p95 | time_to_reached: runs, median / p95 | path length median / p95 | '
          'direction switches median / p95 | wall time |', '|---|---|---|---|---|---|---|---|']
    mc_rows, batches = monte_carlo(args.cases)
    mc += mc_rows
    text = '\n'.join([
        '# Results: the paper reproduced, then beaten',
        '',
        f'Generated on {datetime.date.today().isoformat()} by '
        '`.venv/bin/python scripts/reproduce_paper.py` '
        f'(--seeds {args.seeds} --cases {args.cases}); do not edit by hand.',
        'Plant: Section 5.1 values (config/forklift_nav.yaml), uniform pose noise within 0.01 m '
        'and 0.001 rad, slip angle -0.1 sgn(dtheta/dt), PLC loop at 100 Hz, outer loop at '
        f"{1.0 / PARAMS['period']:g} Hz (T = {PARAMS['period']:g} s); the friction (92)-(93) "
        'with exp(-|v|/v_s) and the viscous term (0.5 N s) |v|/r_r inside the sgn bracket: as '
        'printed, with v, neither keeps the friction odd in the speed.',
        '',
        "- *paper's laws*: Section 3's laws alone (misprints corrected as docs/controller.md "
        "lists them; in (83)-(84) also v'_1, which belongs to the virtual truck and so enters as "
        "k_v1 rho cos(alpha) - v'_1 in real coordinates; alpha' not "
        'saturated, no final approach, no progress watchdog) on a truck with no speed, '
        'acceleration or steering-rate limits, as the paper simulates it.',
        "- *ours, paper's truck*: our whole controller on that same truck (planning the "
        'steering at 8 rad/s, which the PLC\'s PD follows within milliseconds).',
        '- *ours, real truck*: our whole controller within |v| <= 1.5 m/s, |dv/dt| <= 1 m/s^2, '
        '|d delta/dt| <= 1.5 rad/s.',
        "- *noise*: the paper's \"random signals with bounds\" read two ways (`noise_model`, "
        '`--noise-model`): *per-sample*, a fresh uniform draw for every reading, or *bias*, '
        "one uniform draw per run from its seed, held as a constant offset.",
        '- two times to the goal, as in `sim.scenario` and `sim.montecarlo`: '
        '*time_to_within_tolerance*, from when the true pose stays within '
        f'{TOLERANCE} to the end; *time_to_reached*, when the controller reports `reached`.',
        '',
        *table,
        '',
        "## Which reading of the noise reproduces the paper",
        '',
        "The paper's laws on Figs. 6-9 (gains of Section 5.1) under each noise reading, with "
        'the slip of Section 5.1 on and off (without noise one run: it is deterministic).',
        '',
        *readings,
        '',
        "Only the bias reading reproduces the paper's figures, and only without the slip "
        'acting near the goal. The poses at 8 s mostly show the approach, which the noise '
        'barely changes; what tells the readings apart is what follows. With a fresh draw every '
        'sample the laws never settle: near the goal the bearing to it carries the position '
        'noise divided by rho, and k_v2 l turns it into steering noise. The slip prevents it as '
        'well, even without noise: the truck slips by the full 0.1 rad whenever it turns faster '
        'than about 0.03 rad/s (sgn smoothed over `plant.slip_rate_scale` = 0.01 rad/s), and '
        'the laws keep turning near the goal. With one offset per run and no slip both laws '
        'settle on the measured goal, so the true pose ends at minus the offset: the paper\'s '
        'y = -0.010 for both laws is an offset n_y = +0.010, at the noise bound. In that reading '
        f"the robust law's pose at 8 s is the paper's within {robust[0]:.3f} m and "
        f"{robust[1]:.3f} rad, the nominal law's within {nominal[0]:.3f} m and "
        f'{nominal[1]:.3f} rad (medians), the robust law well ahead, as in Fig. 7.',
        '',
        f'## Monte Carlo: {args.cases} random start/goal pairs',
        '',
        'Starts and goals uniform in a 10 m x 10 m square with any headings, slip on, '
        '60 s each, the real truck\'s limits for every controller (the peers\' laws are '
        'reimplemented from docs/baselines.md and run through the same limiter).',
        '',
        *mc,
        '',
        '## Docking: precision and speed',
        '',
        'Per-sample noise, slip on; the Monte Carlo pairs as above.',
        '',
        *docking_targets(args.cases, batches),
        '',
        f'## Docking speed, the peers and the pallet entry: {args.cases} pairs',
        '',
        'Starts within 6 m of the origin, goals within 2 m, any headings, seed 22 '
        '(`forklift_nav.sim.docking_speed`; `benchmarks/docking_speed.py` prints the same). LB '
        'is the larger of the straight line\'s time at |v| <= v_max, |dv/dt| <= a_max and the '
        'heading change at v_max / l.',
        '',
        *docking_speed_lines(args.cases, figures),
        '',
        'Figures (seed 0, per-sample noise): `figures/fig06_09.png`, `figures/fig10_13.png`, '
        '`figures/fig14_17.png`, `figures/fig18_21.png`; the pallet entries: '
        '`figures/pallet_entry.png`.',
        ''])
    (args.out / 'results.md').write_text(text)
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
