"""The real `forklift_visualizer` process through rclpy and DDS, alone and on the whole graph.

Alone, a test node plays the NAV200 driver (`pose`) and the controller (`odom`,
`controller_status`) and reads `driven_path` and `markers`. On the graph (`bringup.Graph`, the
simulated truck), every topic rviz/forklift_nav.rviz shows has a publisher, and the markers
follow the driver's pose.
"""
from __future__ import annotations

from collections.abc import Iterator
import importlib.util
import math
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from process_harness import Processes, ros_args, tool
import pytest
from rclpy.qos import qos_profile_system_default
from ros_harness import namespace, RosTestNode
from visualization_msgs.msg import Marker, MarkerArray
import yaml

from forklift_nav.core.geometry import compose, Pose2D, quaternion_to_yaw
from forklift_nav.core.health import ERROR, HealthReport, OK
from forklift_nav.nodes.forklift_visualizer import NO_TF
from forklift_nav.params.params_file import default_params_file, node_params
from forklift_nav.ros import diagnostics
from forklift_nav.ros.messages import pose_message
from forklift_nav.ros.visualization import Footprint
from forklift_nav.ros.visualizer_parameters import VISUALIZER
from forklift_nav.tools.bringup import build_parser, Graph

pytestmark = pytest.mark.dds
RVIZ = Path(__file__).resolve().parents[2] / 'rviz' / 'forklift_nav.rviz'
FOOTPRINT = Footprint.from_params(VISUALIZER.resolve())
HAS_TF2_ROS = importlib.util.find_spec('tf2_ros') is not None


def stamp_of(ns: int) -> object:
    stamp = PoseStamped().header.stamp
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
    return stamp


def status_message(level: int, mode: str, goal: Pose2D | None) -> DiagnosticStatus:
    gx, gy, gt = goal or (math.nan,) * 3
    return diagnostics.to_message(HealthReport(
        name='configuration controller', level=level, message=mode, hardware_id='cc',
        values={'mode': mode, 'goal_x': gx, 'goal_y': gy, 'goal_theta': gt}),
        'configuration_controller')


def by_ns(array: MarkerArray) -> dict[str, Marker]:
    return {m.ns: m for m in array.markers}


class Rig(RosTestNode):
    """The visualizer process and a test node that feeds it."""

    def __init__(self, processes: Processes, tag: str, **params: object) -> None:
        super().__init__('visualizer_test')
        self.ns = namespace(tag)
        # The schema's defaults are the shipped file's (tested below); `-p` would lose to it.
        self.process = processes.start('forklift_visualizer', *ros_args(self.ns, params))
        node = self.node
        self.pose_pub = node.create_publisher(PoseStamped, f'{self.ns}/pose',
                                              qos_profile_system_default)
        self.odom_pub = node.create_publisher(Odometry, f'{self.ns}/odom', 10)
        self.status_pub = node.create_publisher(DiagnosticStatus,
                                                f'{self.ns}/controller_status', 10)
        self.paths: list[PathMsg] = []
        self.markers: list[MarkerArray] = []
        node.create_subscription(PathMsg, f'{self.ns}/driven_path', self.paths.append, 10)
        node.create_subscription(MarkerArray, f'{self.ns}/markers', self.markers.append, 10)
        self.spin_until(lambda: all(p.get_subscription_count() for p in (
            self.pose_pub, self.odom_pub, self.status_pub))
            and node.count_publishers(f'{self.ns}/markers'), 'the visualizer to start')

    def pose(self, pose: Pose2D, stamp_ns: int, frame: str = 'map') -> MarkerArray:
        """Publish one pose at 10 Hz, as the driver does, until it is drawn; the markers."""
        self.markers.clear()
        msg = pose_message(pose, frame, stamp_of(stamp_ns))
        self.pose_pub.publish(msg)
        # Again every 0.1 s: the first may go before the match.
        again = self.node.create_timer(0.1, lambda: self.pose_pub.publish(msg))
        try:
            return self.spin_until(lambda: next(
                (m for m in self.markers if 'footprint' in by_ns(m)
                 and by_ns(m)['footprint'].pose.position.x == pose.x), None),
                f'markers at {pose}')
        finally:
            self.node.destroy_timer(again)

    def odom(self, pose: Pose2D, stamp_ns: int) -> None:
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.header.stamp = stamp_of(stamp_ns)
        msg.pose.pose = pose_message(pose, 'odom', msg.header.stamp).pose
        self.odom_pub.publish(msg)


@pytest.fixture
def rig(processes: Processes) -> Iterator[Rig]:
    started = Rig(processes, 'vis', **{'path.max_poses': 4})
    yield started
    started.close()


def test_the_path_is_bounded_and_spaced_and_the_markers_follow_pose_and_status(rig):
    t = 1_000_000_000
    first = rig.pose(Pose2D(1.0, 2.0, 0.0), t)
    outline = by_ns(first)['footprint']
    assert outline.header.frame_id == 'map' and by_ns(first)['mode'].text == (
        'no controller_status')
    assert [(p.x, p.y) for p in outline.points] == FOOTPRINT.corners()

    rig.status_pub.publish(status_message(OK, 'forward', Pose2D(5.0, 2.0, math.pi / 2)))
    drawn = rig.spin_until(lambda: next((by_ns(m) for m in rig.markers
                                         if by_ns(m)['goal'].action == Marker.ADD), None),
                           'the goal drawn')
    assert drawn['mode'].text == 'forward' and drawn['goal'].pose.position.x == 5.0
    assert drawn['footprint'].color.g > 0.5 > drawn['footprint'].color.r

    for k in range(1, 12):                # 0.03 m apart: every other pose joins the path
        rig.pose(Pose2D(1.0 + 0.03 * k, 2.0, 0.0), t + k * 100_000_000)
    path = rig.spin_until(lambda: rig.paths and rig.paths[-1].poses[-1].pose.position.x > 1.29
                          and rig.paths[-1], 'the path at the last pose')
    xs = [round(p.pose.position.x, 6) for p in path.poses]
    assert xs == [1.12, 1.18, 1.24, 1.3], xs     # 1.0, 1.06 dropped: 4 poses kept
    assert path.header.frame_id == 'map'

    rig.status_pub.publish(status_message(ERROR, 'stopped: stale pose', None))
    gone = rig.spin_until(lambda: next((by_ns(m) for m in rig.markers
                                        if by_ns(m)['goal'].action == Marker.DELETE), None),
                          'the goal deleted')
    assert gone['mode'].text == 'stopped: stale pose' and gone['footprint'].color.r > 0.5


def test_poses_in_another_frame_are_not_drawn(rig):
    rig.pose(Pose2D(0.0, 0.0, 0.0), 1_000_000_000)
    rig.markers.clear()
    rig.pose_pub.publish(pose_message(Pose2D(7.0, 0.0, 0.0), 'odom', stamp_of(2_000_000_000)))
    rig.spin_until(lambda: 'pose ignored' in rig.process.output(), 'the warning')
    assert not any(by_ns(m)['footprint'].pose.position.x == 7.0 for m in rig.markers
                   if 'footprint' in by_ns(m))


@pytest.mark.skipif(HAS_TF2_ROS, reason='tf2_ros is installed: the transforms go to /tf')
def test_without_tf2_ros_the_visualizer_says_so_once_and_draws_on(rig):
    for k in range(5):
        rig.odom(Pose2D(0.1 * k, 0.0, 0.0), 1_000_000_000 + k * 40_000_000)
        rig.pose(Pose2D(2.0 + 0.1 * k, 1.0, 0.0), 1_000_000_000 + k * 40_000_000)
    output = rig.process.output()
    assert output.count(NO_TF) == 1 and 'Traceback' not in output, output


@pytest.mark.skipif(not HAS_TF2_ROS, reason='needs tf2_ros (apt)')
def test_map_odom_base_link_put_base_link_at_the_nav200_pose(rig):
    from tf2_msgs.msg import TFMessage
    seen: dict[tuple[str, str], Pose2D] = {}

    def on_tf(msg: TFMessage) -> None:
        for t in msg.transforms:
            r = t.transform.rotation
            seen[(t.header.frame_id, t.child_frame_id)] = Pose2D(
                t.transform.translation.x, t.transform.translation.y,
                quaternion_to_yaw(r.x, r.y, r.z, r.w))
    rig.node.create_subscription(TFMessage, '/tf', on_tf, 100)
    # The truck stands: whichever odom samples have arrived, the odometry at the pose's
    # stamp is the same.
    odom, nav200, t = Pose2D(0.5, -0.2, 0.3), Pose2D(2.0, 1.1, math.pi / 2), 1_000_000_000
    k = iter(range(10**6))

    def publish() -> None:                  # as the controller and the driver, at 20 Hz
        stamp_ns = t + next(k) * 40_000_000
        rig.odom(odom, stamp_ns)
        rig.pose_pub.publish(pose_message(nav200, 'map', stamp_of(stamp_ns)))
    timer = rig.node.create_timer(0.05, publish)
    try:
        rig.spin_until(lambda: ('map', 'odom') in seen and ('odom', 'base_link') in seen,
                       'map -> odom and odom -> base_link on /tf')
    finally:
        rig.node.destroy_timer(timer)
    assert seen[('odom', 'base_link')] == pytest.approx(odom)
    base_in_map = compose(seen[('map', 'odom')], seen[('odom', 'base_link')])
    assert base_in_map == pytest.approx(nav200)


def test_a_bad_parameter_stops_it_with_one_clear_line(processes):
    bad = processes.start('forklift_visualizer', *ros_args(
        namespace('bad'), {'footprint.width': -1.0}))
    assert bad.wait(30.0) == 1
    output = bad.output()
    assert 'cannot start' in output and 'footprint.width' in output
    assert 'Traceback' not in output, output


def test_declared_defaults_equal_the_params_file_and_the_script_is_installed():
    shipped = node_params('forklift_visualizer')
    assert {name: value for name, value in shipped.items() if name in VISUALIZER} == (
        VISUALIZER.defaults())
    assert tool('forklift_visualizer')


def rviz_topics() -> tuple[set[str], set[str]]:
    """The topics rviz/forklift_nav.rviz shows (displays) and publishes (tools), relative."""
    manager = yaml.safe_load(RVIZ.read_text())['Visualization Manager']

    def names(items: list[dict]) -> set[str]:
        return {i['Topic']['Value'].lstrip('/') for i in items if 'Topic' in i}
    return names(manager['Displays']), names(manager['Tools'])


def test_on_the_simulated_graph_every_topic_the_rviz_config_shows_is_published(tmp_path):
    tester = RosTestNode('rviz_topics_test')
    ns = namespace('graph')
    graph = Graph(build_parser().parse_args(['--namespace', ns, '--start', '3', '3', '0',
                                             '--log-dir', str(tmp_path / 'logs')]))
    visualizer = Processes(tmp_path)
    arrays: list[MarkerArray] = []
    poses: list[PoseStamped] = []
    statuses: list[DiagnosticStatus] = []
    try:
        visualizer.start('forklift_visualizer', *ros_args(ns, params_file=default_params_file()))
        tester.node.create_subscription(MarkerArray, f'{ns}/markers', arrays.append, 10)
        tester.node.create_subscription(PoseStamped, f'{ns}/pose', poses.append, 10)
        tester.node.create_subscription(DiagnosticStatus, f'{ns}/controller_status',
                                        statuses.append, 10)
        shown, published = rviz_topics()
        node = tester.node

        def unpublished() -> list[str]:
            return sorted(t for t in shown - published if not node.count_publishers(f'{ns}/{t}'))
        tester.spin_until(lambda: not unpublished(), 'a publisher of every topic shown',
                          timeout=40.0)
        # What the config publishes (the "2D Goal Pose" tool) is what the controller takes.
        assert published == {'goal_pose'}
        tester.spin_until(lambda: node.count_subscribers(f'{ns}/goal_pose'), 'its subscriber')
        # The outline is drawn at the driver's poses: the truck at its start, standing.
        def at_a_pose() -> Marker | None:
            fixes = {(p.pose.position.x, p.pose.position.y) for p in poses}
            return next((m for a in arrays if (m := by_ns(a).get('footprint')) is not None
                         and (m.pose.position.x, m.pose.position.y) in fixes), None)
        drawn = tester.spin_until(at_a_pose, "the outline at a driver's pose")
        assert (drawn.pose.position.x, drawn.pose.position.y) == pytest.approx((3.0, 3.0),
                                                                               abs=0.05)
        # ... and say what the controller says (at start: stale pose, until the fixes come).
        tester.spin_until(lambda: any(by_ns(a)['mode'].text in {m.message for m in statuses}
                                      for a in arrays if 'mode' in by_ns(a)),
                          "the controller's status drawn")
    finally:
        visualizer.stop_all()
        graph.stop()
        tester.close()
