#!/usr/bin/env python3
"""Run every benchmark and write docs/benchmarks.md: each figure, its target, command and date.

    .venv/bin/python benchmarks/report.py [--duration S] [--out docs/benchmarks.md]

Each benchmark runs as its own process with `--json`, one after the other (they measure time
and CPU, so nothing else should run meanwhile); `--duration` sets the seconds of each latency
and recording run (30). A benchmark is a measurement: a figure that misses its target is
written as measured, marked "missed".
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
import datetime
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
Report = dict[str, Any]


@dataclass(frozen=True)
class Figure:
    """One row: what, from which benchmark, measured how, against which target."""

    what: str
    benchmark: str
    measured: Callable[[Report], str]
    met: Callable[[Report], bool]
    target: str


FIGURES = (
    Figure('controller step (a supervised drive to the goal, replayed)', 'core_speed',
           lambda r: f"{r['controller_step_us']:.1f} us", lambda r: r['controller_step_us'] <= 50,
           '<= 50 us'),
    Figure('supervised step (pose check, odometry, 3 feedback samples per pose)', 'core_speed',
           lambda r: f"{r['supervised_step_us']:.1f} us (+{r['supervision_overhead_percent']:.0f}"
                     f" %), {r['supervision_faults']} faults",
           lambda r: r['supervision_faults'] == 0, '0 faults on the honest drive'),
    Figure('pose check per fix', 'core_speed', lambda r: f"{r['pose_check_us']:.1f} us",
           lambda r: r['pose_check_us'] <= 50, '<= 50 us'),
    Figure('one 60 s closed-loop scenario', 'core_speed',
           lambda r: f"{r['scenario_real_time_factor']:.0f} x real time",
           lambda r: r['scenario_real_time_factor'] >= 200, '>= 200 x'),
    Figure('Monte Carlo, 500 trucks in one batch (best of 3)', 'core_speed',
           lambda r: f"{r['batch_truck_seconds_per_second']:.0f} truck-s/s",
           lambda r: r['batch_truck_seconds_per_second'] >= 20000, '>= 20 000 truck-s/s'),
    Figure('docking, 200 pairs: ours / graceful (median, common cases)', 'docking_speed',
           lambda r: f"{r['median_ours_over_graceful']:.2f} ({r['ours_docked']} and "
                     f"{r['graceful_docked']} of {r['cases']} docked)",
           lambda r: r['median_ours_over_graceful'] <= 0.85
           and r['ours_docked'] == r['cases'], '<= 0.85, all docked'),
    Figure('docking, 200 pairs: t / lower bound', 'docking_speed',
           lambda r: f"median {r['median_over_bound']:.2f}, p90 {r['p90_over_bound']:.2f}",
           lambda r: r['median_over_bound'] <= 2.2, 'median <= 2.2'),
    Figure('docking at 5 mm / 2 mrad: time_to_reached against 2 cm / 10 mrad', 'docking_speed',
           lambda r: f"{r['tight_median_time_to_reached'] / r['median_time_to_reached']:.2f} x "
                     f"({r['tight_reached']} reached)",
           lambda r: r['tight_median_time_to_reached'] <= 1.3 * r['median_time_to_reached']
           and r['tight_reached'] == r['cases'], '<= 1.3 x, all reached'),
    Figure('pallet entry of 1.2 m, 200 pairs: within the tolerances the whole way',
           'docking_speed',
           lambda r: f"{r['entry_kept']} of {r['cases']}, largest lateral "
                     f"{1e3 * r['entry_max_lateral']:.1f} mm; {r['entry_median_cost']:+.1f} s",
           lambda r: r['entry_kept'] == r['cases'], 'all, 0.02 m / 0.01 rad'),
    Figure('everyday moves: 1 m back, turn by pi, 5 cm sideways', 'docking_speed',
           lambda r: ', '.join(f"{m['time_to_reached']:.1f} s" for m in r['everyday'].values()),
           lambda r: all(m['time_to_reached'] is not None
                         and m['time_to_reached'] <= m['target']
                         for m in r['everyday'].values()),
           '3.0 s, 6.3 s, 8 s'),
    Figure('NAV200 driver: reply on the pty -> PoseStamped in another process', 'nav200_latency',
           lambda r: f"p50 {r['latency_ms']['p50']:.2f} ms, p99 {r['latency_ms']['p99']:.2f} ms;"
                     f" CPU {r['driver_cpu_percent_of_one_core']:.1f} %",
           lambda r: all(r['met'].values()), 'p99 <= 2 ms, CPU <= 2 %'),
    Figure('PLC bridge: drive_command -> its frame on the pty', 'plc_latency',
           lambda r: f"p50 {r['latency_p50_ms']:.2f} ms, p99 {r['latency_p99_ms']:.2f} ms; CPU "
                     f"{r['cpu_percent']:.1f} %",
           lambda r: r['latency_p99_ms'] <= 2 and r['cpu_percent'] <= 2,
           'p99 <= 2 ms, CPU <= 2 %'),
    Figure('whole graph: NAV200 reply -> the PLC frame answering it', 'graph_latency',
           lambda r: f"p50 {r['latency']['p50_ms']:.2f} ms, p99 {r['latency']['p99_ms']:.2f} ms;"
                     f" CPU {r['cpu_total_percent']:.1f} % (controller "
                     f"{controller_cpu(r):.1f} %)",
           lambda r: r['latency']['p99_ms'] <= 5 and r['cpu_total_percent'] <= 10,
           'p99 <= 5 ms, CPU <= 10 %'),
    Figure('the same, a stranger joining and leaving every 2 s', 'graph_latency_join',
           lambda r: f"p50 {r['latency']['p50_ms']:.2f} ms, p99 {r['latency']['p99_ms']:.2f} ms;"
                     f" longest publish {longest_publish(r):.1f} ms",
           lambda r: r['latency']['p99_ms'] <= 10 and longest_publish(r) < 20,
           'p99 <= 10 ms, publishes < 20 ms'),
    Figure('the same, 2 busy processes on the 2 cores', 'graph_latency_cpu',
           lambda r: f"p50 {r['latency']['p50_ms']:.2f} ms, p99 {r['latency']['p99_ms']:.2f} ms;"
                     f" longest publish {longest_publish(r):.1f} ms",
           lambda r: True, 'reported'),
    Figure('the main job (bringup, (3, 3, 0) to the origin), runs in a row', 'main_job',
           lambda r: runs_summary(r['main_job']),
           lambda r: r['main_job']['fault_stops'] == 0
           and r['main_job']['reached'] == r['main_job']['runs'], 'all reached, no fault stop'),
    Figure('three graphs on one domain, the third 5 s after the first two', 'main_job',
           lambda r: runs_summary(r['three_graphs']),
           lambda r: r['three_graphs']['fault_stops'] == 0
           and r['three_graphs']['reached'] == 3, 'all reached, no fault stop'),
    Figure('offline replay of a bag through the controller', 'bags',
           lambda r: f"{r['replay']['poses_per_second']:.0f} poses/s",
           lambda r: r['replay']['poses_per_second'] >= 20000, '>= 20 000 poses/s'),
    Figure('recording 10 topics at 100 Hz', 'bags',
           lambda r: f"{r['record']['written']} of {r['record']['published']} written in "
                     f"{r['record']['seconds']:.0f} s, recorder CPU "
                     f"{r['record']['recorder_cpu_percent']:.0f} %",
           lambda r: r['record']['lost'] == 0, 'no loss'),
)


def controller_cpu(report: Report) -> float:
    """The controller node's share of the graph's CPU, in % of one core."""
    return float(sum(v for k, v in report['cpu_percent_of_one_core'].items()
                     if 'configuration_controller' in k))


def longest_publish(report: Report) -> float:
    """[ms] the longest publish of pose or drive_feedback in any node of the graph."""
    return max((p['longest_ms'] for p in report['publishes'].values()), default=float('nan'))


def runs_summary(runs: Report) -> str:
    """'N of M reached (a-b s), K fault stops'."""
    times = runs['reached_after_s']
    span = f' ({min(times):.1f}-{max(times):.1f} s)' if times else ''
    return f"{runs['reached']} of {runs['runs']} reached{span}, {runs['fault_stops']} fault stops"


def commands(duration: float) -> dict[str, list[str]]:
    """The command line of each benchmark, as run here."""
    seconds = ['--duration', f'{duration:g}']
    return {'core_speed': ['core_speed.py'], 'docking_speed': ['docking_speed.py'],
            'nav200_latency': ['nav200_latency.py', *seconds],
            'plc_latency': ['plc_latency.py', *seconds],
            'graph_latency': ['graph_latency.py', *seconds],
            'graph_latency_join': ['graph_latency.py', *seconds, '--join'],
            'graph_latency_cpu': ['graph_latency.py', *seconds, '--cpu-load', '2'],
            'main_job': ['main_job.py', '--runs', '10'], 'bags': ['bags.py', *seconds]}


def run(args: list[str]) -> Report:
    """One benchmark's JSON report."""
    out = subprocess.run([sys.executable, str(ROOT / 'benchmarks' / args[0]), *args[1:],
                          '--json'], capture_output=True, text=True, check=True, timeout=1800)
    report: Report = json.loads(out.stdout)
    return report


def page(reports: dict[str, Report], runs: dict[str, list[str]], command: str) -> str:
    """docs/benchmarks.md."""
    now = datetime.datetime.now().astimezone()
    lines = ['# Benchmarks', '',
             f'Generated by `{command}` on {now:%Y-%m-%d %H:%M %Z}; do not edit by hand. '
             f'{os.cpu_count()} cores, Python {platform.python_version()}, '
             f'load average {os.getloadavg()[0]:.2f} at the end. A benchmark measures; it '
             'asserts nothing. The latency tails are the wake-ups of Python processes: on the '
             'truck, a real-time priority for the driver, the controller and the bridge '
             '(`chrt -f 50`) is the lever (nav200_driver.md).', '',
             '| what | command | measured | target |', '|---|---|---|---|']
    for f in FIGURES:
        report = reports[f.benchmark]
        verdict = '' if f.met(report) else ' (missed)'
        cmd = ' '.join(['benchmarks/' + runs[f.benchmark][0], *runs[f.benchmark][1:]])
        lines.append(f'| {f.what} | `{cmd}` | {f.measured(report)}{verdict} | {f.target} |')
    return '\n'.join(lines) + '\n'


def main() -> int:
    """Run the benchmarks and write the page."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--out', type=Path, default=ROOT / 'docs' / 'benchmarks.md')
    args = parser.parse_args()
    runs = commands(args.duration)
    reports = {}
    for name, argv in runs.items():
        print(f'report: running {name}', flush=True)
        reports[name] = run(argv)
    command = '.venv/bin/python benchmarks/report.py' + (
        f' --duration {args.duration:g}' if args.duration != 30.0 else '')
    args.out.write_text(page(reports, runs, command))
    print(f'report: wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
