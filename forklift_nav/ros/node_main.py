"""The `main()` every node shares: init, spin, and a clean stop on Ctrl-C or SIGTERM.

rclpy's own signal handler shuts the context down before `finally` runs, so a node could not
send its last words (a zero-speed command) over DDS; and an exception raised by a signal
handler inside rclpy's C++ calls can come out as a RuntimeError instead of KeyboardInterrupt.
So SIGINT and SIGTERM only set a flag here; the spin loop sees it within 0.1 s, the node says
what it must while the context is still up, and then everything is torn down. A node that
cannot start (a bad parameter) is reported in one fatal log line and exit code 1.

`init` is rclpy.init with the transport this package's processes use: Fast DDS over UDP on
the loopback and the network, not its shared-memory transport. With shared memory a publish
from Python blocked now and then for 0.2-0.4 s (once or twice a minute on the simulated graph,
more often while a node joins) with the GIL held, so every thread of the process stood: the
PLC emulator missed its feedback, the NAV200 its fixes, and the checks rightly stopped the
truck. Over UDP, none in 150 s. An explicit `FASTDDS_BUILTIN_TRANSPORTS` is respected.
"""
from __future__ import annotations

from collections.abc import Callable
import os
import signal
import threading
from typing import Any, TypeVar

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

N = TypeVar('N', bound=Node)
TRANSPORTS = 'UDPv4'     # Fast DDS's builtin transports for our processes (see above)


def init(args: list[str] | None = None, **options: Any) -> None:
    """rclpy.init, with Fast DDS on `TRANSPORTS` unless the environment says otherwise."""
    os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', TRANSPORTS)
    rclpy.init(args=args, **options)


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM (instead of raising in the middle of a call)."""
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    return stop


def run_node(make_node: Callable[[], N], args: list[str] | None = None,
             last_words: Callable[[N], None] | None = None, name: str = 'forklift_nav') -> int:
    """Build a node, spin it until Ctrl-C, SIGTERM or shutdown, then call `last_words`.

    Returns the process exit code: 0 after a clean stop, 1 if the node could not start.
    """
    init(args, signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()
    node = None
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    except (ParameterException, ValueError) as exc:
        rclpy.logging.get_logger(name).fatal(f'cannot start: {exc}')
        return 1
    finally:
        if node is not None:
            if last_words is not None:
                last_words(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
