"""Who publishes a command topic: the one-commander rule of `plc_bridge` (docs/plc_bridge.md).

The bridge takes `drive_command` only while exactly one publisher is on the topic and that
publisher's node is the truck's controller. rclpy (Jazzy) gives a message no publisher gid,
so a message cannot be traced to its sender: the rule is checked on the ROS graph instead, on
every message and on a timer.

The controller applies the same graph reading to `goal_pose`: `foreign_publishers` are those
not on its allow-list of goal senders.

`commander_verdict` is the decision itself, on plain (node name, node namespace, gid) tuples,
so it is tested without DDS; `CommanderCheck` adds the grace for a graph that is still
discovering a publisher; `graph_publishers` reads the tuples from a node's graph
(`Node.get_publishers_info_by_topic`). No rclpy import is needed here at run time.

This stops accidents (a demo laptop, a stray `ros2 topic pub`), not an attacker: node names
can be chosen freely. SROS2 access control is the answer to that (docs/security.md).
"""
from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
import math
import time
from typing import Any

UNKNOWN_NAME = '_NODE_NAME_UNKNOWN_'    # rmw_dds_common: the endpoint's node is not known yet
DISCOVERY_GRACE = 0.5   # [s] a publisher may stay unattributed this long before it is a fault

Publisher = tuple[str, str, Sequence[int]]      # node name, node namespace, endpoint gid


@dataclass(frozen=True)
class Verdict:
    """What to do with the command topic now.

    `accept`: its messages may be used. Otherwise `reason` says why not; `pending` means only
    that discovery has not caught up yet (drop the messages, but no fault so far).
    """

    accept: bool
    reason: str = ''
    pending: bool = False

    @property
    def blocked(self) -> bool:
        """A fault: someone other than the commander publishes (or nobody known does)."""
        return not self.accept and not self.pending


ACCEPT = Verdict(True)


def fully_qualified(namespace: str, name: str) -> str:
    """`/ns/name` (`/name` in the root namespace)."""
    return f'{namespace.rstrip("/")}/{name}'


def gid_text(gid: Sequence[int]) -> str:
    """A gid as `ros2 topic info -v` prints it: hex bytes joined by dots."""
    return '.'.join(f'{byte:02x}' for byte in gid)


def describe(publisher: Publisher) -> str:
    """A publisher for a log line: its node's fully qualified name and its gid."""
    name, namespace, gid = publisher
    who = 'a node not yet discovered' if name == UNKNOWN_NAME else fully_qualified(namespace,
                                                                                 name)
    return f'{who} (gid {gid_text(gid)})'


def commander_verdict(publishers: Sequence[Publisher], commander: str, topic: str,
                      message: bool) -> Verdict:
    """Whether `topic` may be followed, given its publishers and the commander's full name.

    Exactly one publisher whose node is `commander` (fully qualified): accepted. No publisher
    at all is fine while nothing arrives, but a message with none in the graph, or a sole
    publisher whose node is not known yet, is `pending` (discovery lags the data by a few
    milliseconds). A sole publisher of another node, or any second publisher (whoever it is,
    even a second node of the commander's name), is a fault.
    """
    if not publishers:
        if not message:
            return ACCEPT
        return Verdict(False, f'drive_command arrives but {topic} has no publisher in the '
                       f'graph; only {commander} may command', pending=True)
    if len(publishers) == 1:
        name, namespace, _ = publishers[0]
        if fully_qualified(namespace, name) == commander:
            return ACCEPT
        reason = (f'{topic} is published by {describe(publishers[0])}, not by the '
                  f'commander {commander}')
        return Verdict(False, reason, pending=name == UNKNOWN_NAME)
    foreign = [p for p in publishers if fully_qualified(p[1], p[0]) != commander]
    if not foreign:
        what, foreign = 'all of them with its name', list(publishers)
    elif len(foreign) < len(publishers):
        what = 'foreign'
    else:
        what = 'none of them it'
    listed = ', '.join(describe(p) for p in foreign)
    return Verdict(False, f'{len(publishers)} publishers on {topic}, where only {commander} '
                   f'may command; {what}: {listed}')


def foreign_publishers(publishers: Sequence[Publisher],
                       allowed: Collection[str]) -> list[Publisher]:
    """The publishers whose node is not in `allowed`.

    An entry of `allowed` is a node name (in any namespace) or a fully qualified one (`/ns/name`);
    a node not yet discovered is never allowed.
    """
    return [p for p in publishers
            if p[0] == UNKNOWN_NAME or not {p[0], fully_qualified(p[1], p[0])} & set(allowed)]


class CommanderCheck:
    """`commander_verdict` over time: a pending verdict becomes a fault after `grace`.

    A periodic check counts messages as arriving for `grace` after the last one, so a stream
    from nobody in the graph is caught, but not the last message of a commander that has just
    left. `publishers()` gives the topic's publishers now (`graph_publishers` in the node);
    `clock` gives monotonic seconds.
    """

    def __init__(self, publishers: Callable[[], Sequence[Publisher]], topic: str,
                 commander: str, *, grace: float = DISCOVERY_GRACE,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.topic = topic
        self.commander = commander
        self._publishers = publishers
        self._grace = grace
        self._clock = clock
        self._pending_since: float | None = None
        self._last_message = -math.inf

    def check(self, message: bool) -> Verdict:
        """The verdict now; `message`: a message has just arrived (else: a periodic check)."""
        now = self._clock()
        if message:
            self._last_message = now
        arriving = now - self._last_message < self._grace
        verdict = commander_verdict(self._publishers(), self.commander, self.topic, arriving)
        if not verdict.pending:
            self._pending_since = None
            return verdict
        if self._pending_since is None:
            self._pending_since = now
        if now - self._pending_since <= self._grace:
            return verdict
        return Verdict(False, f'{verdict.reason} (for more than {self._grace:g} s)')


def graph_publishers(node: Any, topic: str) -> list[Publisher]:
    """The publishers of a fully qualified `topic` in an rclpy node's graph."""
    return [(info.node_name, info.node_namespace, tuple(info.endpoint_gid))
            for info in node.get_publishers_info_by_topic(topic)]
