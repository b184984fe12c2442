"""QoS of recorded topics, chosen from the recorded offers as rosbag2 does.

`playback_qos` and `request_qos` follow rosbag2's player and recorder
(`rosbag2_storage/qos.cpp`); the rclpy side of the conversion is `forklift_nav.ros.qos`.
"""
from __future__ import annotations

from collections.abc import Sequence

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

INFINITE = QosTime(9223372036, 854775807)   # RMW_DURATION_INFINITE, as rosbag2 writes it


UNSPECIFIED = QosTime(0, 0)


DEFAULT_DEPTH = 10    # rmw_qos_profile_default.depth, rosbag2's default history


def default_qos(depth: int = DEFAULT_DEPTH) -> Qos:
    """rosbag2's `Rosbag2QoS{}`: reliable, volatile, keep last `depth`, nothing else set."""
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, QosDurability.VOLATILE,
               UNSPECIFIED, UNSPECIFIED, QosLiveliness.SYSTEM_DEFAULT, UNSPECIFIED, False)


def _compatibility(qos: Qos) -> tuple[object, ...]:
    # What decides matching; history and lifespan are local (rosbag2 leaves them out too).
    return (qos.reliability, qos.durability, qos.deadline, qos.liveliness,
            qos.liveliness_lease_duration)


def playback_qos(profiles: Sequence[Qos]) -> Qos:
    """The QoS to publish a recorded topic with, as rosbag2's player chooses it.

    No recorded offer: the default. All offers alike: that offer with the default history
    (recorders see history `unknown`, depth 0, from the graph). Mixed offers: the default.
    """
    if not profiles or any(_compatibility(p) != _compatibility(profiles[0]) for p in profiles):
        return default_qos()
    return profiles[0]._replace(history=QosHistory.KEEP_LAST, depth=DEFAULT_DEPTH)


def request_qos(profiles: Sequence[Qos], depth: int) -> Qos:
    """The QoS to subscribe with to these offers, as rosbag2's recorder chooses it.

    Reliable only if every publisher is, transient local only if every publisher is, so that
    the subscription matches all of them; deadline and liveliness unset.
    """
    reliable = bool(profiles) and all(p.reliability == QosReliability.RELIABLE
                                      for p in profiles)
    latched = bool(profiles) and all(p.durability == QosDurability.TRANSIENT_LOCAL
                                     for p in profiles)
    return default_qos(depth)._replace(
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE)


