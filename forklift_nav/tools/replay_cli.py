"""`python -m forklift_nav.replay`: a bag through the controller library, from the command line.

    python -m forklift_nav.replay BAG [--namespace NS] [--params-file F] [-p NAME=VALUE ...]
        [--plot FILE.png] [--json]

The replay itself is `forklift_nav.bags.replay`. `--params-file` (a ROS 2 params file) and
`-p` replace the shipped parameters, to see what another gain set would have commanded on the
same drive. `--plot` draws the path, rho/alpha/phi, v_d and delta_d over time.

Topics are looked up under `--namespace`, or under the one namespace the bag has a
PoseStamped `pose` topic in. A missing, unclosed or damaged bag, a bag without `pose`, a topic
of the wrong type or a bad parameter gives a one-line error and exit code 2.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import json
from pathlib import Path

from forklift_nav.bags.reader import BagError
from forklift_nav.bags.replay import load_params, replay, summary
from forklift_nav.tools.cli import OneLineParser


def build_parser() -> argparse.ArgumentParser:
    """The command line of `python -m forklift_nav.replay`."""
    parser = OneLineParser(prog='python -m forklift_nav.replay',
                     description='Replay a bag through the controller library and compare.')
    parser.add_argument('bag', type=Path)
    parser.add_argument('--namespace', help="of the topics, e.g. /truck1 (default: the bag's)")
    parser.add_argument('--params-file', type=Path, help='ROS 2 params file to replay with')
    parser.add_argument('-p', dest='overrides', action='append', default=[],
                        metavar='NAME=VALUE', help='one parameter to replay with (repeatable)')
    parser.add_argument('--plot', type=Path, metavar='FILE.png')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `python -m forklift_nav.replay`."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        params, changed = load_params(args.params_file, args.overrides)
    except (ValueError, KeyError, TypeError) as exc:
        parser.error(str(exc))
    try:
        result = replay(args.bag, params, args.namespace, changed)
    except BagError as exc:
        parser.error(str(exc))
    print(json.dumps(result.to_json()) if args.json else summary(result), flush=True)
    if args.plot is not None:
        from forklift_nav.tools.plots import plot_replay
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_replay(result, args.plot)
    return 0


