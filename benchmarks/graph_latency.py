#!/usr/bin/env python3
"""End-to-end latency and CPU use of the node graph (targets: p99 <= 5 ms, CPU <= 10 %).

    .venv/bin/python benchmarks/graph_latency.py [--duration 30] [--join] [--cpu-load N]
                                                  [--json]

This process plays the hardware: a NAV200 emulator and a PLC emulator on ptys, and the truck's
body that the PLC's wheel moves (the controller checks every pose against the wheels). The real
`nav200_driver`, `configuration_controller` and `plc_bridge` run as processes between them.
Latency: from the last byte of a NAV200 position reply written on the pty to the arrival of the
PLC command frame that answers it. The truck drives to a goal 90 m ahead and its reported pose
sways 3 cm sideways, so every pose asks for a new steering angle and the answering frame is the
first one carrying a new value after the reply. The wheels do not see the sway, so the
controller is told that its NAV200 is that noisy (`SWAY_MODEL`): the benchmark measures time,
not docking, and the pose check must take the sway as the noise it is told of. CPU: utime +
stime of the three node processes (DDS threads included) and of this process (both emulators),
over the run, in % of one core. Publishes: each node's longest publish of `pose` and
`drive_feedback`, from the summary it logs when it stops (`ros.worker_output.WorkerPublisher`).
Under load: `--join` runs `forklift_nav.tools.graph_joiner` beside the graph for the whole run
(a stranger's participant with a reader on every topic, joining and leaving every 2 s, on rmw's
own transports), and `--cpu-load N` N busy processes. The graph stays on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set), as bringup's does.
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

from proc_stats import cpu_seconds, percentiles_ms

from forklift_nav.nav200.emulator import Nav200Emulator
from forklift_nav.params.params_file import default_params_file
from forklift_nav.plc.emulator import PlcEmulator
from forklift_nav.plc.protocol import CommandFrame
from forklift_nav.sim.plant import Body, PlantParams
from forklift_nav.tools import graph_joiner
from forklift_nav.tools.truck_graph import write_run_params

BIN = Path(sys.executable).parent
# The sway as the controller's pose noise (a sinusoid of 3 cm: sigma 2.1 cm), and tolerances
# that noise supports.
SWAY_MODEL = {'pose_noise.sigma_xy': 0.03, 'xy_tolerance': 0.2, 'yaw_tolerance': 0.05}


class Frames:
    """Arrival times of command frames whose steering value changed."""

    def __init__(self) -> None:
        self.changes: list[float] = []
        self._last: float | None = None
        self._lock = threading.Lock()

    def __call__(self, command: CommandFrame, t: float) -> None:
        """Record the arrival time `t` of a frame if its steering value changed."""
        with self._lock:
            if command.delta != self._last:
                self.changes.append(t)
            self._last = command.delta


START, GOAL = (-45.0, 0.0, 0.0), ('45', '0', '0')      # 60 s of driving at 1.5 m/s


def sway(body: Body, t0: float):
    """The body's pose, swaying 3 cm sideways with a 2 s period."""
    def pose() -> tuple[float, float, float]:
        t = time.monotonic() - t0
        return body.x, body.y + 0.03 * math.sin(math.pi * t), body.theta
    return pose


SUMMARY = re.compile(r'publish of (?P<what>.+?): (?P<n>\d+) times, the longest '
                     r'(?P<ms>[\d.]+) ms, (?P<slow>\d+) over')


def publishes(logs: Path) -> dict[str, dict[str, float]]:
    """The nodes' publish summaries from their logs: the longest [ms] and how many were slow."""
    found = {}
    for log in sorted(logs.glob('*.log')):
        for match in SUMMARY.finditer(log.read_text(errors='replace')):
            found[f'{log.stem}: {match["what"]}'] = {
                'count': int(match['n']), 'longest_ms': float(match['ms']),
                'slow': int(match['slow'])}
    return found


def loads(ns: str, join: bool, cpu_load: int) -> list[subprocess.Popen]:
    """The joiner and the busy loops of the run, started now."""
    started = graph_joiner.busy_loops(cpu_load)
    if join:
        started.append(graph_joiner.start(
            ns, 2.0, os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')))
    return started


def run(duration: float, join: bool = False, cpu_load: int = 0) -> dict:
    """Latency percentiles, CPU use and publishes of the node graph over `duration` seconds."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    tmp = Path(tempfile.mkdtemp(prefix='graph_latency_'))
    frames = Frames()
    body = Body(PlantParams.from_config(), *START, slip=False)
    nav200 = Nav200Emulator(sway(body, time.monotonic()), link_path=str(tmp / 'nav200')).start()
    plc = PlcEmulator(link_path=str(tmp / 'plc'), on_command=frames,
                      on_step=body.advance).start()
    ns = f'/bench{os.getpid()}'
    ports = write_run_params(tmp / 'ports.yaml', ns, {'nav200_driver': {'port': nav200.path},
                                                      'plc_bridge': {'port': plc.path},
                                                      'configuration_controller': SWAY_MODEL})
    common = ['--ros-args', '-r', f'__ns:={ns}', '--params-file', str(default_params_file()),
              '--params-file', str(ports)]
    running = {name: subprocess.Popen([str(BIN / name), *common],
                                      stdout=(tmp / f'{name}.log').open('w'),
                                      stderr=subprocess.STDOUT)
               for name in ('nav200_driver', 'plc_bridge', 'configuration_controller')}
    load: list[subprocess.Popen] = []
    try:
        goal = subprocess.run([str(BIN / 'send_goal'), *GOAL, '--ros-args', '-r',
                               f'__ns:={ns}'], capture_output=True, text=True, timeout=60)
        if goal.returncode != 0:
            raise RuntimeError(f'send_goal failed: {goal.stderr}')
        time.sleep(3.0)                                  # warm up: DDS matched, truck enabled
        load = loads(ns, join, cpu_load)
        start = time.monotonic()
        cpu0 = {name: cpu_seconds(p.pid) for name, p in running.items()}
        own0 = time.process_time()
        time.sleep(duration)
        wall = time.monotonic() - start
        cpu = {name: 100.0 * (cpu_seconds(p.pid) - cpu0[name]) / wall
               for name, p in running.items()}
        cpu['emulators (this process)'] = 100.0 * (time.process_time() - own0) / wall
    finally:
        for p in load:
            p.terminate()
            p.wait(timeout=10)
        for p in running.values():
            p.send_signal(signal.SIGINT)
        for p in running.values():
            p.wait(timeout=10)
        nav200.stop()
        plc.stop()
    replies = [s.written for s in nav200.sent_positions
               if s.written is not None and start <= s.written <= start + wall]
    latencies = []
    for written in replies:
        answer = next((t for t in frames.changes if t >= written), None)
        if answer is not None and answer - written < 0.1:
            latencies.append(answer - written)
    return {'latency': percentiles_ms(latencies), 'replies': len(replies),
            'cpu_percent_of_one_core': cpu, 'cpu_total_percent': sum(cpu.values()),
            'duration_s': wall, 'join': join, 'cpu_load': cpu_load,
            'publishes': publishes(tmp)}


def main() -> int:
    """Run the benchmark and print its report, as text or JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--join', action='store_true',
                        help='a stranger joins and leaves every 2 s (graph_joiner)')
    parser.add_argument('--cpu-load', type=int, default=0, metavar='N',
                        help='N busy processes beside the graph')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    if args.duration <= 0.0 or args.cpu_load < 0:
        parser.error('--duration must be > 0 and --cpu-load >= 0')
    report = run(args.duration, args.join, args.cpu_load)
    if args.json:
        print(json.dumps(report))
        return 0
    lat = report['latency']
    print(f"NAV200 reply -> PLC command frame: p50 {lat['p50_ms']:.2f} ms, "
          f"p99 {lat['p99_ms']:.2f} ms, max {lat['max_ms']:.2f} ms "
          f"({lat['n']} of {report['replies']} replies answered; target p99 <= 5 ms)")
    for name, pct in report['cpu_percent_of_one_core'].items():
        print(f'CPU {name:28s} {pct:5.2f} % of one core')
    print(f"CPU of the whole graph: {report['cpu_total_percent']:.2f} % (target <= 10 %)")
    for what, p in report['publishes'].items():
        print(f"longest publish, {what}: {p['longest_ms']:.1f} ms of {p['count']} "
              f"({p['slow']} over 20 ms)")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
