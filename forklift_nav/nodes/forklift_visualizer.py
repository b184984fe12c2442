"""`forklift_visualizer`: the truck for rviz2 (rviz/forklift_nav.rviz), in frame `map`.

Topics (relative, so the node runs under a namespace):
- in: `pose` (geometry_msgs/PoseStamped, sensor-data QoS, the NAV200 driver's O_b),
  `odom` (nav_msgs/Odometry, the controller's wheel odometry), `controller_status`
  (diagnostic_msgs/DiagnosticStatus: level, mode and the goal the controller holds);
- out: `driven_path` (nav_msgs/Path, bounded by `path.*`), `markers`
  (visualization_msgs/MarkerArray: outline, mode, goal; `ros.visualization`);
- `/tf` where tf2_ros is installed (apt): map -> odom at each pose (the NAV200 pose times the
  inverse of the odometry at its stamp, stamped `tf.transform_tolerance` ahead) and
  odom -> base_link at each odom. Without tf2_ros that is said once in the log and nothing
  is broadcast; everything else works, as every display but Odometry and TF is in `map`.
The node only draws: it never publishes anything a truck acts on.
"""
from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry, Path
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from rclpy.time import Time
from visualization_msgs.msg import MarkerArray

from forklift_nav.core.geometry import Pose2D
from forklift_nav.ros.messages import planar_pose
from forklift_nav.ros.node_main import run_node
from forklift_nav.ros.parameters import declare
from forklift_nav.ros.visualization import (
    ControllerView,
    Footprint,
    map_to_odom,
    markers,
    OdomHistory,
    PathTrail,
    transform_message,
)
from forklift_nav.ros.visualizer_parameters import VISUALIZER

NO_TF = ('tf2_ros is not installed: map -> odom -> base_link is not broadcast (rviz2 still '
         'shows pose, path, markers and goal in map; its Odometry and TF displays need tf)')


def tf_broadcaster(node: Node) -> Any:
    """tf2_ros's TransformBroadcaster on `node`, or None where tf2_ros is not installed."""
    try:
        from tf2_ros import TransformBroadcaster
    except ImportError:
        return None
    return TransformBroadcaster(node)


class ForkliftVisualizerNode(Node):
    """Wires `ros.visualization` to the graph's poses, odometry and controller status."""

    def __init__(self) -> None:
        super().__init__(VISUALIZER.node)
        values = declare(self, VISUALIZER)
        self._frame = values['frame_id']
        self._footprint = Footprint.from_params(values)
        self._trail = PathTrail(values['path.max_poses'], values['path.min_spacing'],
                                values['path.min_turn'])
        self._odom = OdomHistory()
        self._odom_frame = ''                  # from the odometry: the child of map -> odom
        self._odom_tolerance_ns = round(values['tf.odom_tolerance'] * 1e9)
        self._future = Duration(seconds=values['tf.transform_tolerance'])
        self._truck: Pose2D | None = None
        self._stamp = self.get_clock().now().to_msg()
        self._controller: ControllerView | None = None
        self._path_pub = self.create_publisher(Path, 'driven_path', QoSProfile(depth=1))
        self._markers_pub = self.create_publisher(MarkerArray, 'markers', 10)
        self.create_subscription(PoseStamped, 'pose', self._on_pose, qos_profile_sensor_data)
        self.create_subscription(Odometry, 'odom', self._on_odom, QoSProfile(depth=10))
        self.create_subscription(DiagnosticStatus, 'controller_status', self._on_status,
                                 QoSProfile(depth=10))
        self._tf = tf_broadcaster(self)
        if self._tf is None:
            self.get_logger().warning(NO_TF)
        self.get_logger().info(
            f"drawing in '{self._frame}': driven_path (up to {values['path.max_poses']} "
            f"poses), markers; outline {self._footprint.front:g} m ahead of and "
            f"{self._footprint.rear:g} m behind O_b, {self._footprint.width:g} m wide")

    def _stamp_of(self, msg: Any) -> Any:
        """The message's stamp, or now for an unstamped one."""
        stamp = msg.header.stamp
        return stamp if (stamp.sec or stamp.nanosec) else self.get_clock().now().to_msg()

    def _on_pose(self, msg: PoseStamped) -> None:
        pose = planar_pose(msg)
        if msg.header.frame_id != self._frame or not all(math.isfinite(v) for v in pose):
            self.get_logger().warning(
                f"pose ignored: frame '{msg.header.frame_id}' (drawing in '{self._frame}') "
                'or not finite', throttle_duration_sec=5.0)
            return
        self._truck, self._stamp = pose, self._stamp_of(msg)
        if self._trail.add(pose, self._frame, self._stamp):
            self._path_pub.publish(self._trail.message(self._frame, self._stamp))
        self._publish_markers()
        stamp_ns = Time.from_msg(self._stamp).nanoseconds
        odom_base = self._odom.at(stamp_ns, self._odom_tolerance_ns)
        if odom_base is None:
            if self._tf is not None:
                self.get_logger().warning(
                    'map -> odom not sent: no odom within tf.odom_tolerance of the pose',
                    throttle_duration_sec=5.0)
            return
        ahead = (Time.from_msg(self._stamp) + self._future).to_msg()
        self._send(transform_message(self._frame, self._odom_frame,
                                     map_to_odom(pose, odom_base), ahead))

    def _on_odom(self, msg: Odometry) -> None:
        pose = planar_pose(msg.pose)          # PoseWithCovariance: .pose like a PoseStamped's
        if not all(math.isfinite(v) for v in pose):
            return
        stamp = self._stamp_of(msg)
        self._odom.add(Time.from_msg(stamp).nanoseconds, pose)
        self._odom_frame = msg.header.frame_id
        self._send(transform_message(msg.header.frame_id, msg.child_frame_id, pose, stamp))

    def _on_status(self, msg: DiagnosticStatus) -> None:
        view = ControllerView.from_status(msg)
        if view != self._controller:          # the status comes with every pose: draw changes
            self._controller = view
            self._publish_markers()

    def _publish_markers(self) -> None:
        self._markers_pub.publish(markers(self._footprint, self._frame, self._stamp,
                                          self._truck, self._controller))

    def _send(self, transform: TransformStamped) -> None:
        if self._tf is not None:
            self._tf.sendTransform(transform)


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav forklift_visualizer`."""
    return run_node(ForkliftVisualizerNode, args, name=VISUALIZER.node)


if __name__ == '__main__':
    raise SystemExit(main())
