"""The QoS of every topic, chosen once (docs/real_time.md has the table and the reasons).

REP-2003: a driver publishes its measurements reliable and volatile (the system default,
written out: Fast DDS's own default may differ by version), and the control path subscribes
best effort, so that nothing it needs waits on a retransmission, and a late joiner (rviz2,
`ros2 bag record`) is sent nothing old. Commands are reliable, volatile and 10 deep, as
ros2_control's controllers subscribe to theirs (SystemDefaultsQoS): the PLC bridge takes every
one in order, refuses the bad ones one by one and times each out. Status, odometry and goals
keep rclpy's default (reliable, volatile, 10), which rviz2, `ros2 topic pub` and Nav2 use.
"""
from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    qos_profile_sensor_data,
    QoSProfile,
    ReliabilityPolicy,
)

__all__ = ['COMMAND', 'DEFAULT', 'MEASUREMENT', 'MEASUREMENT_IN', 'WHEELS_IN']

# A driver's measurements: pose, pose_with_covariance, drive_feedback, sim/true_*.
MEASUREMENT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# The control path's subscriptions to them (SensorDataQoS: best effort, volatile, 5).
MEASUREMENT_IN = qos_profile_sensor_data
# The controller's drive_feedback: best effort too, but 10 deep, 0.4 s at 25 Hz, so that the
# wheels waiting at a pose's stamp are all there when it is read.
WHEELS_IN = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
# drive_command, both ends.
COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
# controller_status, odom, goal_pose, markers, /diagnostics.
DEFAULT = QoSProfile(depth=10)
