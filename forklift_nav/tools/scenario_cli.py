"""`python -m forklift_nav.scenario`: simulate drives to a goal from the command line.

    python -m forklift_nav.scenario --start X Y THETA --goal X Y THETA [--duration S]
        [--law robust|nominal|graceful|docking|astolfi] [--no-noise]
        [--noise-model per-sample|bias] [--no-slip] [--seed N]
        [--k-v1 K] [--k-v2 K] [--k-v3 K] [--epsilon E] [--xy-tolerance M]
        [--yaw-tolerance RAD] [--json] [--batch FILE.csv] [--plot FILE.png]
        [--params-file FILE.yaml]

Each run is `forklift_nav.sim.scenario.run_scenario`. With `--json` one JSON object is
printed with the keys of `ScenarioResult.to_json` (both times to the goal, `time_to_reached`
and `time_to_within_tolerance`, and `mode_times`). `--batch` runs every row of a CSV file
(header sx,sy,stheta,gx,gy,gtheta,seed) and prints one such line per row. `--params-file` is
a ROS 2 params file read as the nodes read it: what it sets replaces the shipped values, the
rest stay; `--noise-model` defaults to its `plant_simulator` `noise_model` (shipped:
per-sample). Starts and goals must lie in the controller's workspace (`workspace.*`, the goals
the node takes). Bad arguments, a bad params file or a bad batch row give a one-line error
and exit code 2.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import csv
import json
import math
from pathlib import Path

from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.sim.parameters import NOISE_MODELS, PLANT_SIMULATOR
from forklift_nav.sim.plant import PlantParams
from forklift_nav.sim.scenario import LAWS, make_controller, run_scenario, summary
from forklift_nav.tools.cli import count, finite, OneLineParser, positive

MAX_DURATION = 3600.0   # [s] of simulated time; a run of an hour takes minutes already
GAINS = {'k-v1': 'k_v1 [1/s] of (44)', 'k-v2': 'k_v2 [1/s] of (45), 2 k_v1 < k_v2 < 1/T',
         'k-v3': 'k_v3 [m/s], bound of the robust term', 'epsilon': 'boundary layer [1/s]',
         'xy-tolerance': 'goal reached: position [m]',
         'yaw-tolerance': 'goal reached: heading [rad]'}


def _duration(text: str) -> float:
    value = positive(text)
    if value > MAX_DURATION:
        raise argparse.ArgumentTypeError(f'at most {MAX_DURATION:g} s: {text}')
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m forklift_nav.scenario`."""
    parser = OneLineParser(prog='python -m forklift_nav.scenario',
                           description='Simulate the forklift driving to a goal pose.')
    parser.add_argument('--start', nargs=3, type=finite, metavar=('X', 'Y', 'THETA'),
                        help='start pose [m, m, rad] in the map frame')
    parser.add_argument('--goal', nargs=3, type=finite, metavar=('X', 'Y', 'THETA'),
                        help='goal pose [m, m, rad] in the map frame')
    parser.add_argument('--batch', type=Path, metavar='FILE.csv',
                        help='rows sx,sy,stheta,gx,gy,gtheta,seed; one JSON line each')
    parser.add_argument('--duration', type=_duration, default=60.0, metavar='S',
                        help=f'simulated time [s] per run, at most {MAX_DURATION:g} '
                             '(default 60)')
    parser.add_argument('--law', choices=LAWS, default='robust',
                        help='robust or nominal (the paper), or a baseline (default robust)')
    parser.add_argument('--no-noise', action='store_true',
                        help='exact NAV200 readings (no position and heading noise)')
    parser.add_argument('--noise-model', choices=NOISE_MODELS, default=None,
                        help='per-sample: a fresh uniform draw per reading; bias: one constant '
                             "offset per run from the seed, which reproduces the paper's "
                             "figures (default: the params file's noise_model, per-sample)")
    parser.add_argument('--no-slip', action='store_true', help='no slip angle at O_b')
    parser.add_argument('--seed', type=count, default=0, metavar='N',
                        help='seed (>= 0) of the NAV200 noise (default 0)')
    for flag, meaning in GAINS.items():
        parser.add_argument(f'--{flag}', type=positive, default=None, metavar='K',
                            help=f'{meaning}, instead of the params file\'s')
    parser.add_argument('--json', action='store_true', help='print one JSON object per run')
    parser.add_argument('--plot', type=Path, metavar='FILE.png',
                        help='draw the run (path, errors, commands) into a PNG')
    parser.add_argument('--params-file', type=Path, default=None, metavar='FILE.yaml',
                        help='ROS 2 params file over the shipped values (default: the '
                             "shipped config/forklift_nav.yaml)")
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
            if seed < 0:
                raise ValueError(f'{path}:{line}: seed must be >= 0 in {row}')
            rows.append((values[:3], values[3:], seed))
    return rows


def _check_in_workspace(what: str, pose: Sequence[float], params: dict) -> None:
    """Refuse a pose outside `workspace.*`, where the controller node refuses goals."""
    x_min, x_max = params['workspace.x_min'], params['workspace.x_max']
    y_min, y_max = params['workspace.y_min'], params['workspace.y_max']
    if not (x_min <= pose[0] <= x_max and y_min <= pose[1] <= y_max):
        raise ValueError(f'{what} ({pose[0]:g}, {pose[1]:g}) is outside the workspace '
                         f'x [{x_min:g}, {x_max:g}], y [{y_min:g}, {y_max:g}] m')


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
        params = CONTROLLER.resolve(args.params_file)
        simulator = PLANT_SIMULATOR.resolve(args.params_file)
        plant = PlantParams.from_params(simulator)
        noise_model = args.noise_model or simulator['noise_model']
        for number, (start, goal, _) in enumerate(runs, start=1):
            where = f'row {number}: ' if args.batch is not None else ''
            _check_in_workspace(f'{where}start', start, params)
            _check_in_workspace(f'{where}goal', goal, params)
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    for start, goal, seed in runs:
        result = run_scenario(start, goal, duration=args.duration, law=args.law,
                              noise=not args.no_noise, noise_model=noise_model,
                              slip=not args.no_slip, seed=seed,
                              record=args.plot is not None, params_file=args.params_file,
                              plant=plant, **overrides)
        print(json.dumps(result.to_json()) if args.json else summary(result), flush=True)
        if args.plot is not None:
            from forklift_nav.tools.plots import plot_runs
            try:
                args.plot.parent.mkdir(parents=True, exist_ok=True)
                plot_runs([result], args.plot)
            except OSError as exc:
                parser.error(f'cannot write {args.plot}: {exc.strerror or exc}')
    return 0


