"""The test side of every DDS test: an rclpy node in a context of its own, spun by hand.

Waits are conditions with deadlines, never sleeps; `close()` releases the node, its executor
and its context. Import it only after conftest has set the DDS domain.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import os
from typing import Any, Generic, TypeVar

from diagnostic_msgs.msg import DiagnosticArray
from process_harness import Process
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.task import Future
from waiting import wait_until

TIMEOUT = 15.0      # for conditions that normally hold within a second or two
T = TypeVar('T')
M = TypeVar('M')


def namespace(tag: str) -> str:
    """A namespace of this test process, so that parallel runs never cross topics."""
    return f'/t{os.getpid()}_{tag}'


@dataclass
class Status:
    """The latest report of one diagnostic task."""

    level: int                      # forklift_nav.core.health OK, WARN, ERROR, STALE
    message: str
    values: dict[str, str]
    levels_seen: set[int] = field(default_factory=set)   # every level it ever reported


class Diagnostics:
    """The latest `/diagnostics` status by (hardware_id, task).

    A task is the status name without its `node: ` prefix.
    """

    def __init__(self, node: Node) -> None:
        self.latest: dict[tuple[str, str], Status] = {}
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_message, 50)

    def _on_message(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            key = (status.hardware_id, status.name.split(': ', 1)[-1])
            seen = self.latest[key].levels_seen if key in self.latest else set()
            level = ord(status.level)
            self.latest[key] = Status(level, status.message,
                                      {kv.key: kv.value for kv in status.values}, seen | {level})

    def get(self, hardware_id: str, task: str) -> Status | None:
        return self.latest.get((hardware_id, task))

    def level(self, hardware_id: str, task: str) -> int | None:
        status = self.get(hardware_id, task)
        return None if status is None else status.level

    def value(self, hardware_id: str, task: str, key: str) -> str | None:
        status = self.get(hardware_id, task)
        return None if status is None else status.values.get(key)

    def counter(self, hardware_id: str, task: str, key: str) -> int:
        """A count in a task's values; 0 before the task reported one."""
        return int(self.value(hardware_id, task, key) or 0)


class RosTestNode:
    """A node, its executor and its own context, spun by hand.

    `on_spin` actions run before every spin, e.g. a rig republishing a command at its rate
    while the test waits.
    """

    def __init__(self, name: str, namespace: str = '', *, diagnostics: bool = False) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, namespace=namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.on_spin: list[Callable[[], None]] = []
        self._diagnostics = Diagnostics(self.node) if diagnostics else None

    @property
    def diagnostics(self) -> Diagnostics:
        """What arrived on /diagnostics; only for a node made with `diagnostics=True`.

        Not by default: a subscriber of its own would hide whether others subscribe to it.
        """
        if self._diagnostics is None:
            raise AttributeError(f'{self.node.get_name()} was made without diagnostics=True')
        return self._diagnostics

    def spin_once(self) -> None:
        for action in self.on_spin:
            action()
        self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, condition: Callable[[], T], what: str, timeout: float = TIMEOUT) -> T:
        """Spin until `condition()` is truthy; its value.

        After `timeout` seconds, an AssertionError naming `what` (and the latest diagnostics,
        if collected).
        """
        seen = None if self._diagnostics is None else (
            lambda: f'diagnostics {self._diagnostics.latest}')
        return wait_until(condition, what, timeout, self.spin_once, seen)

    def result(self, future: Future, what: str, timeout: float = TIMEOUT) -> Any:
        """Spin until a service call or parameter request is answered; the answer."""
        self.spin_until(future.done, what, timeout)
        return future.result()

    def spin_until_exit(self, process: Process, timeout: float) -> int:
        """Spin while a process runs (it may need this node's answers); its exit code."""
        self.spin_until(lambda: not process.running, f'{process.name} to exit', timeout)
        return process.stop()

    def listen(self, msg_type: type[M], topic: str, qos: QoSProfile | int = 10) -> Heard[M]:
        """Every message of `topic` from now on, kept in order."""
        return Heard(self, msg_type, topic, qos)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Heard(Generic[M]):
    """The messages of one topic a `RosTestNode` heard, in order.

    For "nothing must happen" checks: wait for `next(n)` messages, a proof that the time of n
    of them passed, then look at what they say.
    """

    def __init__(self, ros: RosTestNode, msg_type: type[M], topic: str,
                 qos: QoSProfile | int = 10) -> None:
        self.ros = ros
        self.messages: list[M] = []
        ros.node.create_subscription(msg_type, topic, self.messages.append, qos)

    def next(self, count: int, what: str, timeout: float = TIMEOUT) -> list[M]:
        """Spin until `count` more messages came; those that came meanwhile (at least count)."""
        start = len(self.messages)
        self.ros.spin_until(lambda: len(self.messages) >= start + count,
                            f'{count} more {what}', timeout)
        return self.messages[start:]
