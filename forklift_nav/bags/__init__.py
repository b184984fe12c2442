"""rosbag2 bags without ROS: reading, writing from a thread, recovery, QoS rules and replay.

The bag tools (`bag_record`, `bag_play`, `python -m forklift_nav.replay`) share what is here;
nothing in this room imports rclpy (`message_class` imports a message module on demand).
"""
from forklift_nav.bags.qos import default_qos, playback_qos, request_qos
from forklift_nav.bags.reader import (
    BagError,
    find_topic,
    known_type,
    message_class,
    open_bag,
    read_messages,
    STORAGES,
    TYPESTORE,
)
from forklift_nav.bags.recovery import recover, Recovered
from forklift_nav.bags.writer import BagWriter, FLUSH_PERIOD, WriterStats

__all__ = [
    'FLUSH_PERIOD',
    'STORAGES',
    'TYPESTORE',
    'BagError',
    'BagWriter',
    'Recovered',
    'WriterStats',
    'default_qos',
    'find_topic',
    'known_type',
    'message_class',
    'open_bag',
    'playback_qos',
    'read_messages',
    'recover',
    'request_qos',
]
