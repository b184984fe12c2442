"""`python -m forklift_nav.replay`: a bag through the controller library, from the command line.

    python -m forklift_nav.replay BAG | --last DIR [--namespace NS] [--params-file F]
        [-p NAME=VALUE ...] [--plot FILE.png] [--json]

The replay itself is `forklift_nav.bags.replay`. `--params-file` (a ROS 2 params file) and
`-p` replace the shipped parameters, to see what another gain set would have commanded on the
same drive. `--plot` draws the path, rho/alpha/phi, v_d and delta_d over time.
`--last DIR` replays the newest bag under DIR (`bringup --record DIR` writes one per run there):
the bag directory whose files were written last.

Topics are looked up under `--namespace`, or under the one namespace the bag has a
PoseStamped `pose` topic in. A missing, unclosed or damaged bag, a bag without `pose`, a topic
of the wrong type, a bad parameter or a missing rosbags package gives a one-line error and exit
code 2.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import json
from pathlib import Path

from forklift_nav.tools.cli import OneLineParser, require_rosbags

BAG_FILES = ('metadata.yaml', '*.mcap', '*.db3')   # what makes a directory a bag


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m forklift_nav.replay`."""
    parser = OneLineParser(prog='python -m forklift_nav.replay',
                           description='Replay a bag through the controller library and compare.')
    parser.add_argument('bag', type=Path, nargs='?', help='the bag directory')
    parser.add_argument('--last', type=Path, metavar='DIR',
                        help='replay the newest bag under DIR instead of BAG')
    parser.add_argument('--namespace', help="of the topics, e.g. /truck1 (default: the bag's)")
    parser.add_argument('--params-file', type=Path, help='ROS 2 params file to replay with')
    parser.add_argument('-p', dest='overrides', action='append', default=[],
                        metavar='NAME=VALUE', help='one parameter to replay with (repeatable)')
    parser.add_argument('--plot', type=Path, metavar='FILE.png')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    return parser


def newest_bag(directory: Path) -> Path:
    """The bag directory under `directory` whose files were written last (ValueError if none)."""
    if not directory.is_dir():
        raise ValueError(f'--last {directory}: no such directory')
    bags = {}
    for sub in directory.iterdir():
        files = [f for pattern in BAG_FILES for f in sub.glob(pattern)] if sub.is_dir() else []
        if files:
            bags[sub] = max(f.stat().st_mtime_ns for f in files)
    if not bags:
        raise ValueError(f'--last {directory}: no bag in it')
    return max(bags, key=lambda bag: (bags[bag], bag.name))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `python -m forklift_nav.replay`."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if (args.bag is None) == (args.last is None):
        parser.error('give BAG or --last DIR (one of them)')
    require_rosbags(parser.prog)
    from forklift_nav.bags.reader import BagError
    from forklift_nav.bags.replay import load_params, replay, summary
    try:
        bag = args.bag or newest_bag(args.last)
        params, changed = load_params(args.params_file, args.overrides)
    except (ValueError, KeyError, TypeError) as exc:
        parser.error(str(exc))
    try:
        result = replay(bag, params, args.namespace, changed)
    except BagError as exc:
        parser.error(str(exc))
    print(json.dumps(result.to_json()) if args.json else summary(result), flush=True)
    if args.plot is not None:
        from forklift_nav.tools.plots import plot_replay
        try:
            args.plot.parent.mkdir(parents=True, exist_ok=True)
            plot_replay(result, args.plot)
        except OSError as exc:
            parser.error(f'cannot write {args.plot}: {exc.strerror or exc}')
    return 0


