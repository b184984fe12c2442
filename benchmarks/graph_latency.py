#!/usr/bin/env python3
"""End-to-end latency and CPU use of the node graph (targets: p99 <= 5 ms, CPU <= 10 %).

    .venv/bin/python benchmarks/graph_latency.py [--duration 30] [--json]

This process plays the hardware: a NAV200 emulator and a PLC emulator on ptys, and the truck's
body that the PLC's wheel moves (the controller checks every pose against the wheels). The real
`nav200_driver`, `configuration_controller` and `plc_bridge` run as processes between them.
Latency: from the last byte of a NAV200 position reply written on the pty to the arrival of
the PLC command frame that answers it. The truck drives to a goal 90 m ahead and its reported
pose sways sideways a little, so every pose asks for a new steering angle and the answering
frame is the first one carrying a new value after the reply. CPU: utime + stime of the three
node processes (DDS threads included) and of this process (both emulators), over the run, in %
of one core.
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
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
from forklift_nav.tools.truck_graph import write_run_params

BIN = Path(sys.executable).parent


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


def run(duration: float) -> dict:
    """Latency percentiles and CPU use of the node graph, run for `duration` seconds."""
    tmp = Path(tempfile.mkdtemp(prefix='graph_latency_'))
    frames = Frames()
    body = Body(PlantParams.from_config(), *START, slip=False)
    nav200 = Nav200Emulator(sway(body, time.monotonic()), link_path=str(tmp / 'nav200')).start()
    plc = PlcEmulator(link_path=str(tmp / 'plc'), on_command=frames,
                      on_step=body.advance).start()
    ns = f'/bench{os.getpid()}'
    ports = write_run_params(tmp / 'ports.yaml', ns, {'nav200_driver': {'port': nav200.path},
                                                      'plc_bridge': {'port': plc.path}})
    common = ['--ros-args', '-r', f'__ns:={ns}', '--params-file', str(default_params_file()),
              '--params-file', str(ports)]
    running = {name: subprocess.Popen([str(BIN / name), *common], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.STDOUT)
               for name in ('nav200_driver', 'plc_bridge', 'configuration_controller')}
    try:
        goal = subprocess.run([str(BIN / 'send_goal'), *GOAL, '--ros-args', '-r',
                               f'__ns:={ns}'], capture_output=True, text=True, timeout=60)
        if goal.returncode != 0:
            raise RuntimeError(f'send_goal failed: {goal.stderr}')
        time.sleep(3.0)                                  # warm up: DDS matched, truck enabled
        start = time.monotonic()
        cpu0 = {name: cpu_seconds(p.pid) for name, p in running.items()}
        own0 = time.process_time()
        time.sleep(duration)
        wall = time.monotonic() - start
        cpu = {name: 100.0 * (cpu_seconds(p.pid) - cpu0[name]) / wall
               for name, p in running.items()}
        cpu['emulators (this process)'] = 100.0 * (time.process_time() - own0) / wall
    finally:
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
            'duration_s': wall}


def main() -> int:
    """Run the benchmark and print its report, as text or JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    report = run(args.duration)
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
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
