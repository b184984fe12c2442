"""`python -m forklift_nav.scenario`: simulate drives to a goal from the command line.

    python -m forklift_nav.scenario --start X Y THETA --goal X Y THETA [--duration S]
        [--law robust|nominal|graceful|astolfi] [--no-noise] [--no-slip] [--seed N]
        [--k-v1 K] [--k-v2 K] [--k-v3 K] [--epsilon E] [--xy-tolerance M]
        [--yaw-tolerance RAD] [--json] [--batch FILE.csv] [--plot FILE.png]

Each run is `forklift_nav.sim.scenario.run_scenario`. With `--json` one JSON object is
printed with the keys of `ScenarioResult.to_json`. `--batch` runs every row of a CSV file
(header sx,sy,stheta,gx,gy,gtheta,seed) and prints one such line per row. Bad arguments give
a one-line error and exit code 2.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import csv
import json
import math
from pathlib import Path

from forklift_nav.sim.scenario import LAWS, make_controller, run_scenario, summary
from forklift_nav.tools.cli import OneLineParser


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite number: {text}')
    return value


def _positive(text: str) -> float:
    value = _finite(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'must be > 0: {text}')
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m forklift_nav.scenario`."""
    parser = OneLineParser(prog='python -m forklift_nav.scenario',
                     description='Simulate the forklift driving to a goal pose.')
    parser.add_argument('--start', nargs=3, type=_finite, metavar=('X', 'Y', 'THETA'))
    parser.add_argument('--goal', nargs=3, type=_finite, metavar=('X', 'Y', 'THETA'))
    parser.add_argument('--batch', type=Path, metavar='FILE.csv',
                        help='rows sx,sy,stheta,gx,gy,gtheta,seed; one JSON line each')
    parser.add_argument('--duration', type=_positive, default=60.0)
    parser.add_argument('--law', choices=LAWS, default='robust')
    parser.add_argument('--no-noise', action='store_true')
    parser.add_argument('--no-slip', action='store_true')
    parser.add_argument('--seed', type=int, default=0)
    for flag in ('k-v1', 'k-v2', 'k-v3', 'epsilon', 'xy-tolerance', 'yaw-tolerance'):
        parser.add_argument(f'--{flag}', type=_positive, default=None)
    parser.add_argument('--json', action='store_true', help='print one JSON object per run')
    parser.add_argument('--plot', type=Path, metavar='FILE.png')
    parser.add_argument('--params-file', type=Path, default=None)
    return parser


def _read_batch(path: Path) -> list[tuple[list[float], list[float], int]]:
    header = ['sx', 'sy', 'stheta', 'gx', 'gy', 'gtheta', 'seed']
    with path.open(newline='') as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is None or [h.strip() for h in reader.fieldnames] != header:
            raise ValueError(f'{path}: header must be {",".join(header)}')
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                values = [float(row[h]) for h in header[:6]]
                seed = int(row['seed'])
            except (TypeError, ValueError):
                raise ValueError(f'{path}:{line}: not a number in {row}') from None
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f'{path}:{line}: not a finite number in {row}')
            rows.append((values[:3], values[3:], seed))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `python -m forklift_nav.scenario`."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.batch is None and (args.start is None or args.goal is None):
        parser.error('give --start and --goal, or --batch FILE.csv')
    if args.batch is not None and args.plot is not None:
        parser.error('--plot draws one run; it does not go with --batch')
    overrides = {'k_v1': args.k_v1, 'k_v2': args.k_v2, 'k_v3': args.k_v3,
                 'epsilon': args.epsilon, 'xy_tolerance': args.xy_tolerance,
                 'yaw_tolerance': args.yaw_tolerance}
    try:
        runs = (_read_batch(args.batch) if args.batch is not None
                else [(args.start, args.goal, args.seed)])
        make_controller(args.law, args.params_file, **overrides)  # refuse bad gains up front
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    for start, goal, seed in runs:
        result = run_scenario(start, goal, duration=args.duration, law=args.law,
                              noise=not args.no_noise, slip=not args.no_slip, seed=seed,
                              record=args.plot is not None, params_file=args.params_file,
                              **overrides)
        print(json.dumps(result.to_json()) if args.json else summary(result), flush=True)
        if args.plot is not None:
            from forklift_nav.tools.plots import plot_runs
            args.plot.parent.mkdir(parents=True, exist_ok=True)
            plot_runs([result], args.plot)
    return 0


