#!/usr/bin/env python3
"""The main job again and again, and graphs that join each other (target: no fault stop).

    .venv/bin/python benchmarks/main_job.py [--runs 10] [--json]

- `--runs` times in a row, the README's main job without its plot and bag:
  `bringup --start 3 3 0 --goal 0 0 0`. Reported: how many reached, their times to reached
  (the line bringup prints), and the runs with a safety stop (`stopped by fault` on bringup's
  console, or "stopping the truck" in a node log of the run).
- Three graphs on one domain: `bringup --namespace /truckN --start -(8+N) N 0 --goal 0 N 0`,
  the first two together and the third 5 s later, so that its nodes join two driving graphs.
  Reported alike, per graph.
Each bringup runs on a DDS domain of this process's choosing, on this machine only.
"""
from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

BRINGUP = Path(sys.executable).parent / 'bringup'
REACHED = re.compile(r'reached after ([0-9.]+) s')
FAULT_MARKS = ('stopped by fault', 'stopping the truck')
JOIN_DELAY = 5.0           # [s] before the third graph starts


@dataclass
class Run:
    """One bringup: its exit code, its time to reached (None: not reached), its fault stops."""

    args: list[str]
    exit_code: int
    reached_after: float | None
    fault_stop: bool
    fault: str                 # the first line that tells of it ('' for none)


def start(args: list[str], logs: Path) -> subprocess.Popen[str]:
    """A bringup process with its logs under `logs`."""
    return subprocess.Popen([str(BRINGUP), *args, '--log-dir', str(logs)], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def finish(args: list[str], proc: subprocess.Popen[str], logs: Path) -> Run:
    """Wait for a bringup and read what it printed and what its nodes logged."""
    console, _ = proc.communicate(timeout=300)
    found = REACHED.search(console)
    node_logs = ''.join(p.read_text(errors='replace') for p in logs.rglob('*.log'))
    told = [line for line in (console + node_logs).splitlines()
            if any(mark in line for mark in FAULT_MARKS)]
    return Run(args, proc.returncode, float(found.group(1)) if found else None, bool(told),
               told[0].strip() if told else '')


def main_jobs(runs: int, work: Path) -> list[Run]:
    """The main job `runs` times, one after the other."""
    args = ['--start', '3', '3', '0', '--goal', '0', '0', '0']
    done = []
    for k in range(runs):
        logs = work / f'run{k}'
        done.append(finish(args, start(args, logs), logs))
    return done


def three_graphs(work: Path) -> list[Run]:
    """Three graphs in their namespaces; the third joins the first two after JOIN_DELAY."""
    procs = []
    for n in (1, 2, 3):
        if n == 3:
            time.sleep(JOIN_DELAY)          # the moment of joining is the experiment
        args = ['--namespace', f'/truck{n}', '--start', str(-(8 + n)), str(n), '0',
                '--goal', '0', str(n), '0']
        logs = work / f'truck{n}'
        procs.append((args, start(args, logs), logs))
    return [finish(args, proc, logs) for args, proc, logs in procs]


def summary(runs: list[Run]) -> dict[str, object]:
    """How many reached and in what times, and how many stopped by fault."""
    times = [r.reached_after for r in runs if r.reached_after is not None]
    return {'runs': len(runs), 'reached': len(times), 'reached_after_s': times,
            'fault_stops': sum(r.fault_stop for r in runs),
            'exit_codes': [r.exit_code for r in runs]}


def main() -> int:
    """Run both experiments and print their report, as text or JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=10)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with tempfile.TemporaryDirectory(prefix='main_job_') as tmp:
        work = Path(tmp)
        jobs, graphs = main_jobs(args.runs, work), three_graphs(work)
    report = {'main_job': summary(jobs), 'three_graphs': summary(graphs),
              'details': [asdict(r) for r in jobs + graphs]}
    if args.json:
        print(json.dumps(report))
        return 0
    for name in ('main_job', 'three_graphs'):
        s = report[name]
        times = ', '.join(f'{t:.1f}' for t in s['reached_after_s'])
        print(f"{name}: {s['reached']} of {s['runs']} reached ({times} s), "
              f"{s['fault_stops']} with a fault stop")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
