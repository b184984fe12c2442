"""QoS between rclpy and a bag: a publisher's profile as rosbag2 records it, and back.

The rules for choosing a profile from recorded offers are `forklift_nav.bags.qos`.
"""
from __future__ import annotations

from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from forklift_nav.bags.qos import DEFAULT_DEPTH


def _bag_time(duration: Duration) -> QosTime:
    ns = duration.nanoseconds
    return QosTime(ns // 10**9, ns % 10**9)


def to_bag_qos(profile: QoSProfile) -> Qos:
    """A publisher's QoS (from the graph) as the bag records it."""
    return Qos(QosHistory(int(profile.history)), profile.depth,
               QosReliability(int(profile.reliability)),
               QosDurability(int(profile.durability)), _bag_time(profile.deadline),
               _bag_time(profile.lifespan), QosLiveliness(int(profile.liveliness)),
               _bag_time(profile.liveliness_lease_duration),
               profile.avoid_ros_namespace_conventions)


def _ros_duration(value: QosTime) -> Duration:
    # rmw's infinity (and the older DDS-specific ones of Foxy bags) means "not set".
    if value.sec >= 2**31 - 1:
        return Duration()
    return Duration(seconds=value.sec, nanoseconds=value.nsec)


def to_ros_qos(qos: Qos) -> QoSProfile:
    """A recorded QoS as an rclpy profile.

    Values the graph reports as unknown fall back to the system default.
    """
    def policy(enum: type, value: object, allowed: Sequence[str]) -> object:
        name = getattr(value, 'name', '')
        return enum[name] if name in allowed else enum.SYSTEM_DEFAULT
    keep_all = qos.history == QosHistory.KEEP_ALL
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=qos.depth if qos.depth > 0 else DEFAULT_DEPTH,
        reliability=policy(ReliabilityPolicy, qos.reliability,
                           ('RELIABLE', 'BEST_EFFORT', 'BEST_AVAILABLE')),
        durability=policy(DurabilityPolicy, qos.durability,
                          ('TRANSIENT_LOCAL', 'VOLATILE', 'BEST_AVAILABLE')),
        deadline=_ros_duration(qos.deadline), lifespan=_ros_duration(qos.lifespan),
        liveliness=policy(LivelinessPolicy, qos.liveliness,
                          ('AUTOMATIC', 'MANUAL_BY_TOPIC', 'BEST_AVAILABLE')),
        liveliness_lease_duration=_ros_duration(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


