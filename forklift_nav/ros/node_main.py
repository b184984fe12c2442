"""The `main()` every node shares: init, spin, and a clean stop on Ctrl-C or SIGTERM.

rclpy's own signal handler shuts the context down before `finally` runs, so a node could not
send its last words (a zero-speed command) over DDS; and an exception raised by a signal
handler inside rclpy's C++ calls can come out as a RuntimeError instead of KeyboardInterrupt.
So SIGINT and SIGTERM only set a flag here; the spin loop sees it within 0.1 s, the node says
what it must while the context is still up, and then everything is torn down. A node that
cannot start (a bad parameter) is reported in one fatal log line and exit code 1. ROS arguments
that rcl refuses (a params file that is missing or not YAML, a bad `__ns` or `__node` remap)
end `init` with one line naming them and exit code 2, without rcl's own log lines or a
traceback.

`init` is rclpy.init with the transport this package's processes use
(`forklift_nav.ros.transport`): Fast DDS over UDP under either discovery range, never its
shared memory, whose publishes blocked with the GIL held while a participant joined
(docs/real_time.md). A Fast DDS profile the user names is kept.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
import contextlib
import os
from pathlib import Path
import re
import signal
import sys
import tempfile
import threading
from typing import Any, TypeVar

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from forklift_nav.ros import transport

N = TypeVar('N', bound=Node)


def init(args: list[str] | None = None, **options: Any) -> None:
    """rclpy.init, on the package's Fast DDS transport (`transport.configure`).

    Arguments rcl refuses exit with code 2 and one line (`rcl_error_line`).
    """
    transport.configure(os.environ)
    refused = None
    with _stderr_held() as held:
        try:
            rclpy.init(args=args, **options)
        except rclpy_implementation.RCLError as exc:
            held.discard = True          # rcl's own lines say the same, over several lines
            refused = rcl_error_line(exc)
    if refused is not None:
        argv = sys.argv if args is None else args
        prog = Path(argv[0]).name if argv else 'forklift_nav'
        print(f'{prog}: error: {refused}', file=sys.stderr)
        raise SystemExit(2)


def rcl_error_line(exc: BaseException) -> str:
    """The error of rcl as one line: without the source locations it adds, nor its prefix."""
    text = re.sub(r',? at \S+:\d+', '', str(exc))
    text = text.removeprefix('failed to initialize rcl: ')
    return ' '.join(text.split())


class _Held:
    """Whether what was held is dropped."""

    discard = False


@contextlib.contextmanager
def _stderr_held() -> Iterator[_Held]:
    """Hold what is written to file descriptor 2 (rcl logs there); write it out after.

    Unless `discard` was set: then it is dropped.
    """
    held = _Held()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as buffer:
        os.dup2(buffer.fileno(), 2)
        try:
            yield held
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if not held.discard:
                buffer.seek(0)
                os.write(2, buffer.read())


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM (instead of raising in the middle of a call)."""
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    return stop


def make_executor() -> Executor:
    """The EventsExecutor where this rclpy has it (Jazzy's 7.1.6 does), else the default one.

    The default executor rebuilds its wait set in Python at every wake-up: 1 ms of CPU each
    for the controller, which wakes 45 times a second (poses, drive_feedback at the PLC's
    25 Hz, timers). The EventsExecutor dispatches from C++ and took the controller from 4.0-5.2
    to 2.1-2.9 % of a core (docs/benchmarks.md).
    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor()
    return EventsExecutor()


def split_ros_args(argv: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """(the command's own arguments, its `--ros-args ...`) of a command line (sys.argv's)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    return argv[:len(argv) - len(ros_args)], ros_args


def run_command(name: str, ros_args: list[str], body: Callable[[Node], int]) -> int:
    """`body(node)` for a command-line tool's node `name`, with its ROS arguments: the exit code.

    130 on Ctrl-C; the node and the context are released in any case.
    """
    init([name, *ros_args])
    node = rclpy.create_node(name)
    try:
        return body(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    except Exception:
        # rclpy's SIGINT handler shuts the context down, and the next call on the node (a
        # service_is_ready while it waits) raises for it: that is the Ctrl-C, not a bug.
        if node.context.ok():
            raise
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def run_node(make_node: Callable[[], N], args: list[str] | None = None,
             last_words: Callable[[N], None] | None = None, name: str = 'forklift_nav') -> int:
    """Build a node, spin it until Ctrl-C, SIGTERM or shutdown, then call `last_words`.

    Returns the process exit code: 0 after a clean stop, 1 if the node could not start. An
    error raised while it runs is a bug: the last words are said and the error goes on.
    """
    init(args, signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    try:
        node = make_node()
    except (ParameterException, ValueError) as exc:
        rclpy.logging.get_logger(name).fatal(f'cannot start: {exc}')
        rclpy.try_shutdown()
        return 1
    try:
        executor = make_executor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        if last_words is not None:
            last_words(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
