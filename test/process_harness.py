"""Processes a test starts, each with its output in a log file, stopped however it ends.

Console scripts of the package (or `python -m`). No rclpy here, so that conftest can import
it before its DDS settings.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import TypeVar

import pytest
from waiting import wait_until

BIN = Path(sys.executable).parent
T = TypeVar('T')


def tool(name: str) -> str:
    """A console script of the package, next to the interpreter."""
    path = shutil.which(name, path=str(BIN))
    if path is None:
        pytest.fail(f'no {name} console script in {BIN}; run scripts/setup_venv.sh')
    return path


def command(*args: str) -> list[str]:
    """A console script's command line, or the interpreter's for `-m module` or `-c code`."""
    return [sys.executable, *args] if args[0].startswith('-') else [tool(args[0]), *args[1:]]


def ros_args(namespace: str = '', params: Mapping[str, object] | None = None,
             params_file: Path | None = None) -> list[str]:
    """`--ros-args` for a node: its namespace, a params file, then `-p` values.

    The values are YAML as ROS reads them: bools in lower case, strings quoted.
    """
    args = ['--ros-args']
    if namespace:
        args += ['-r', f'__ns:={namespace}']
    if params_file is not None:
        args += ['--params-file', str(params_file)]
    for name, value in (params or {}).items():
        text = str(value).lower() if isinstance(value, bool) else repr(value)
        args += ['-p', f'{name}:={text}']
    return args


def run_tool(*args: str, timeout: float = 60.0, cwd: Path | None = None,
             env: Mapping[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run a console script (see `command`) to its end; its output captured as text."""
    return subprocess.run(command(*args), capture_output=True, text=True, timeout=timeout,
                          cwd=cwd, env=env)


def run_main(main: Callable[[list[str]], int], args: list[str]) -> int:
    """A command line's `main(args)` run in this process; its exit code, SystemExit included."""
    try:
        return main(args)
    except SystemExit as exc:
        return exc.code


def running(pattern: str) -> str:
    """The pids of processes whose command line matches `pattern` (pgrep -f), or ''.

    For finding what a test left behind.
    """
    return subprocess.run(['pgrep', '-f', pattern], capture_output=True, text=True).stdout


class Process:
    """A started process; its stdout and stderr go to a log file."""

    def __init__(self, args: Sequence[str], log_path: Path,
                 env: Mapping[str, str] | None = None) -> None:
        self.args = list(args)
        self.log_path = log_path
        self._log = log_path.open('w')
        self.proc = subprocess.Popen(self.args, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env)

    @property
    def name(self) -> str:
        return Path(self.args[0]).name

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        """Everything it printed so far."""
        return self.log_path.read_text()

    def stop(self, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
        """Signal it (unless it has exited) and wait; SIGKILL if it hangs. Its exit code."""
        if self.running:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def wait(self, timeout: float) -> int:
        """Wait for it to exit by itself; kill it and fail after `timeout`. Its exit code."""
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop(signal.SIGKILL)
            pytest.fail(f'{self.name} did not exit within {timeout:g} s:\n{self.output()}')
        return self.stop()

    def wait_until(self, condition: Callable[[], T], what: str, timeout: float) -> T:
        """Poll `condition` while the process runs; its value.

        For waits that need no DDS spinning. Fails if the process exits first or `timeout`
        passes.
        """
        def step() -> None:
            if not self.running:
                raise AssertionError(f'{self.name} exited ({self.proc.returncode}) before '
                                     f'{what}:\n{self.output()}')
            time.sleep(0.05)
        return wait_until(condition, what, timeout, step, lambda: '\n' + self.output())


class Processes:
    """The processes of one test (or one module's rig), stopped together by `stop_all`."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.started: list[Process] = []

    def start(self, *args: str, env: Mapping[str, str] | None = None) -> Process:
        """Start a console script or module (see `command`)."""
        return self.launch(command(*args), env, label=args[1] if args[0] == '-m' else args[0])

    def launch(self, args: Sequence[str], env: Mapping[str, str] | None = None,
               label: str = '') -> Process:
        """Start any executable, e.g. one installed elsewhere; its log is `<label><n>.log`."""
        self.directory.mkdir(parents=True, exist_ok=True)
        log = self.directory / f'{label or Path(args[0]).name}{len(self.started)}.log'
        self.started.append(Process(args, log, env))
        return self.started[-1]

    def stop_all(self) -> None:
        """Stop every process still running, the last started first."""
        for process in reversed(self.started):
            process.stop()
