"""What rviz2 shows of the truck: the driven path, the markers and the tf frames (no node).

- `PathTrail`: the driven path as nav_msgs/Path, a pose joining it once the truck has moved
  `min_spacing` or turned `min_turn` from the last one, at most `max_poses` kept;
- `markers`: a MarkerArray in the map frame with the truck's outline at its pose (coloured by
  the controller's level), the controller's mode as text above it, and the goal the
  controller holds (`ControllerView`, read from `controller_status`) as an arrow and an outline;
- `OdomHistory` and `map_to_odom`: REP-105's map -> odom, the NAV200 pose of O_b times the
  inverse of the wheel odometry's pose at the same stamp, so that map -> odom -> base_link
  puts base_link where the NAV200 does; `transform_message` makes the TransformStamped.
The plain parts (poses, interpolation, the outline) use `core.geometry` and are tested
without DDS.
"""
from __future__ import annotations

from bisect import bisect_left
from collections import deque
from dataclasses import dataclass
import math
from typing import Any, NamedTuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from forklift_nav.core.geometry import compose, Pose2D, relative, wrap_angle, yaw_to_quaternion
from forklift_nav.core.health import ERROR, OK, STALE, WARN
from forklift_nav.ros.messages import pose_message

IDENTITY = Pose2D(0.0, 0.0, 0.0)
LINE_WIDTH = 0.04          # [m] of the outlines
TEXT_HEIGHT = 0.3          # [m] of the mode's letters
TEXT_LIFT = 1.0            # [m] the mode floats this high above O_b
ARROW = (0.8, 0.1, 0.1)    # [m] length, shaft and head diameter of the goal's arrow
# By DiagnosticStatus level: green, amber, red, grey (stale); grey too before any status.
COLOURS = {OK: (0.1, 0.8, 0.1), WARN: (1.0, 0.65, 0.0), ERROR: (0.9, 0.1, 0.1),
           STALE: (0.6, 0.6, 0.6)}
GOAL_COLOUR = (0.2, 0.5, 1.0)


class Footprint(NamedTuple):
    """The truck's outline around O_b: `front` ahead, `rear` behind, `width` across [m]."""

    front: float
    rear: float
    width: float

    @classmethod
    def from_params(cls, values: dict[str, Any]) -> Footprint:
        """From the `forklift_visualizer` parameters."""
        return cls(values['footprint.front'],
                   values['truck.wheelbase'] + values['footprint.rear_overhang'],
                   values['footprint.width'])

    def corners(self) -> list[tuple[float, float]]:
        """The closed outline in the truck's frame (x forward, y left), counter-clockwise."""
        half = 0.5 * self.width
        ring = [(self.front, -half), (self.front, half), (-self.rear, half), (-self.rear, -half)]
        return ring + ring[:1]


@dataclass(frozen=True)
class ControllerView:
    """What the markers show of a `controller_status`: level, text and the goal it holds."""

    level: int                 # core.health OK, WARN, ERROR, STALE
    text: str
    goal: Pose2D | None

    @classmethod
    def from_status(cls, msg: DiagnosticStatus) -> ControllerView:
        """Read the level, the message and goal_x/goal_y/goal_theta (NaN: no goal)."""
        values = {kv.key: kv.value for kv in msg.values}
        try:
            goal = Pose2D(*(float(values[f'goal_{k}']) for k in ('x', 'y', 'theta')))
        except (KeyError, ValueError):
            goal = None
        if goal is not None and not all(math.isfinite(v) for v in goal):
            goal = None
        return cls(ord(msg.level), msg.message or values.get('mode', ''), goal)


class PathTrail:
    """The driven path: poses a little apart, the newest `max_poses` of them."""

    def __init__(self, max_poses: int, min_spacing: float, min_turn: float) -> None:
        self._poses: deque[PoseStamped] = deque(maxlen=max_poses)
        self._last: Pose2D | None = None
        self.min_spacing, self.min_turn = min_spacing, min_turn

    def __len__(self) -> int:
        return len(self._poses)

    def add(self, pose: Pose2D, frame_id: str, stamp: Time) -> bool:
        """Append `pose` if it is far enough from the last one; whether it was."""
        last = self._last
        if last is not None and (math.hypot(pose.x - last.x, pose.y - last.y) < self.min_spacing
                                 and abs(wrap_angle(pose.theta - last.theta)) < self.min_turn):
            return False
        self._poses.append(pose_message(pose, frame_id, stamp))
        self._last = pose
        return True

    def message(self, frame_id: str, stamp: Time) -> Path:
        """The path so far."""
        msg = Path()
        msg.header.frame_id, msg.header.stamp = frame_id, stamp
        msg.poses = list(self._poses)
        return msg


class OdomHistory:
    """The odometry's recent poses by stamp, to read the one at a NAV200 pose's stamp."""

    def __init__(self, keep_ns: int = 2_000_000_000) -> None:
        self._stamps: deque[int] = deque()
        self._poses: deque[Pose2D] = deque()
        self._keep_ns = keep_ns

    def add(self, stamp_ns: int, pose: Pose2D) -> None:
        """A new sample; samples older than the newest by `keep_ns` are dropped.

        A stamp older than the newest (a clock that jumped back, a replay started again)
        starts the history afresh.
        """
        if self._stamps and stamp_ns <= self._stamps[-1]:
            self._stamps.clear()
            self._poses.clear()
        self._stamps.append(stamp_ns)
        self._poses.append(pose)
        while self._stamps[0] < stamp_ns - self._keep_ns:
            self._stamps.popleft()
            self._poses.popleft()

    def at(self, stamp_ns: int, tolerance_ns: int) -> Pose2D | None:
        """The pose at `stamp_ns`, interpolated between the samples around it.

        Outside them, the nearest sample if it is at most `tolerance_ns` away, else None.
        """
        stamps = self._stamps
        if not stamps:
            return None
        i = bisect_left(stamps, stamp_ns)
        if i == 0 or i == len(stamps):
            j = 0 if i == 0 else len(stamps) - 1
            return self._poses[j] if abs(stamps[j] - stamp_ns) <= tolerance_ns else None
        t0, t1 = stamps[i - 1], stamps[i]
        a, b = self._poses[i - 1], self._poses[i]
        s = (stamp_ns - t0) / (t1 - t0)
        return Pose2D(a.x + s * (b.x - a.x), a.y + s * (b.y - a.y),
                      a.theta + s * wrap_angle(b.theta - a.theta))


def map_to_odom(map_base: Pose2D, odom_base: Pose2D) -> Pose2D:
    """The map -> odom transform: (map -> base_link) * (odom -> base_link)^-1 at one instant."""
    return compose(map_base, relative(odom_base, IDENTITY))


def transform_message(parent: str, child: str, pose: Pose2D, stamp: Time) -> TransformStamped:
    """The planar transform `parent` -> `child` (the child's pose in the parent)."""
    msg = TransformStamped()
    msg.header.frame_id, msg.header.stamp, msg.child_frame_id = parent, stamp, child
    msg.transform.translation.x, msg.transform.translation.y = pose.x, pose.y
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = yaw_to_quaternion(pose.theta)
    return msg


def _colour(rgb: tuple[float, float, float], alpha: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)


def _marker(ns: str, kind: int, frame_id: str, stamp: Time, pose: Pose2D,
            rgb: tuple[float, float, float], alpha: float = 1.0) -> Marker:
    marker = Marker(ns=ns, id=0, type=kind, action=Marker.ADD)
    marker.header.frame_id, marker.header.stamp = frame_id, stamp
    marker.pose = pose_message(pose, frame_id, stamp).pose
    marker.color = _colour(rgb, alpha)
    return marker


def _outline(ns: str, footprint: Footprint, frame_id: str, stamp: Time, pose: Pose2D,
             rgb: tuple[float, float, float], alpha: float = 1.0) -> Marker:
    marker = _marker(ns, Marker.LINE_STRIP, frame_id, stamp, pose, rgb, alpha)
    marker.scale.x = LINE_WIDTH
    marker.points = [Point(x=x, y=y) for x, y in footprint.corners()]
    return marker


def markers(footprint: Footprint, frame_id: str, stamp: Time, truck: Pose2D | None,
            controller: ControllerView | None) -> MarkerArray:
    """The truck's outline and mode at `truck`, and the controller's goal (deleted if none).

    Before the first pose there is no outline; before the first status the outline is grey.
    """
    out = MarkerArray()
    level = STALE if controller is None else controller.level
    if truck is not None:
        rgb = COLOURS.get(level, COLOURS[STALE])
        out.markers.append(_outline('footprint', footprint, frame_id, stamp, truck, rgb))
        text = _marker('mode', Marker.TEXT_VIEW_FACING, frame_id, stamp,
                       truck._replace(theta=0.0), rgb)
        text.pose.position.z = TEXT_LIFT
        text.scale.z = TEXT_HEIGHT
        text.text = 'no controller_status' if controller is None else controller.text
        out.markers.append(text)
    goal = None if controller is None else controller.goal
    if goal is None:
        for ns in ('goal', 'goal_footprint'):
            gone = Marker(ns=ns, id=0, action=Marker.DELETE)
            gone.header.frame_id, gone.header.stamp = frame_id, stamp
            out.markers.append(gone)
        return out
    arrow = _marker('goal', Marker.ARROW, frame_id, stamp, goal, GOAL_COLOUR)
    arrow.scale.x, arrow.scale.y, arrow.scale.z = ARROW
    out.markers.append(arrow)
    out.markers.append(_outline('goal_footprint', footprint, frame_id, stamp, goal, GOAL_COLOUR,
                                alpha=0.5))
    return out
