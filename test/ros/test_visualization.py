"""What rviz2 is shown, built without DDS: outline, path, markers, map -> odom, the rviz config."""
from __future__ import annotations

import itertools
import math
from pathlib import Path
import random

from builtin_interfaces.msg import Time
from nav_msgs.msg import Path as PathMsg
import pytest
from visualization_msgs.msg import Marker
import yaml

from forklift_nav.core.geometry import compose, Pose2D, wrap_angle
from forklift_nav.core.health import ERROR, HealthReport, OK, WARN
from forklift_nav.ros import diagnostics
from forklift_nav.ros.visualization import (
    COLOURS,
    ControllerView,
    Footprint,
    map_to_odom,
    markers,
    OdomHistory,
    PathTrail,
    transform_message,
)
from forklift_nav.ros.visualizer_parameters import VISUALIZER
from forklift_nav.tools.sros2_policy import truck_enclaves

ROOT = Path(__file__).resolve().parents[2]
RVIZ = ROOT / 'rviz' / 'forklift_nav.rviz'
STAMP = Time(sec=12, nanosec=500)
PARAMS = VISUALIZER.resolve()
FOOTPRINT = Footprint.from_params(PARAMS)


def close(a: Pose2D, b: Pose2D, tol: float = 1e-9) -> bool:
    return (math.hypot(a.x - b.x, a.y - b.y) <= tol
            and abs(wrap_angle(a.theta - b.theta)) <= tol)


def status(level: int, mode: str, goal: tuple[float, float, float] | None) -> ControllerView:
    """A view of a status as the controller publishes it (`diagnostics.to_message`)."""
    gx, gy, gt = goal or (math.nan,) * 3
    report = HealthReport(name='configuration controller', level=level, message=mode,
                          hardware_id='/configuration_controller',
                          values={'mode': mode, 'goal_x': gx, 'goal_y': gy, 'goal_theta': gt})
    return ControllerView.from_status(diagnostics.to_message(report, 'configuration_controller'))


def test_the_outline_holds_o_b_and_the_drive_wheel_with_the_shipped_values():
    assert Footprint(0.3, PARAMS['truck.wheelbase'] + 0.3, 0.9) == FOOTPRINT
    ring = FOOTPRINT.corners()
    assert ring[0] == ring[-1] and len(ring) == 5
    xs, ys = [p[0] for p in ring], [p[1] for p in ring]
    wheel_x = -PARAMS['truck.wheelbase']
    assert min(xs) < wheel_x - 0.15 and max(xs) > 0.0            # the wheel (r_r) inside
    assert max(ys) == pytest.approx(0.45) and min(ys) == pytest.approx(-0.45)
    area = 0.5 * sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in itertools.pairwise(ring))
    assert area == pytest.approx((0.3 + 1.6) * 0.9)              # counter-clockwise


def test_map_to_odom_puts_base_link_where_the_nav200_does():
    rng = random.Random(3)
    for _ in range(200):
        m = Pose2D(rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-math.pi, math.pi))
        o = Pose2D(rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-9, 9))
        assert close(compose(map_to_odom(m, o), o), m, 1e-9)
    # Odometry started at the map's (2, 1) heading +y: map -> odom is that start.
    start = Pose2D(2.0, 1.0, math.pi / 2)
    assert close(map_to_odom(compose(start, Pose2D(3.0, 0.5, 0.2)), Pose2D(3.0, 0.5, 0.2)),
                 start)


def test_the_odometry_is_interpolated_at_a_stamp_and_refused_too_far_outside():
    history = OdomHistory()
    history.add(1_000_000_000, Pose2D(0.0, 0.0, math.pi - 0.1))
    history.add(1_040_000_000, Pose2D(0.4, -0.2, -math.pi + 0.1))  # across +-pi
    mid = history.at(1_010_000_000, 0)
    assert close(mid, Pose2D(0.1, -0.05, math.pi - 0.05), 1e-12)
    tol = 100_000_000
    assert close(history.at(1_090_000_000, tol), Pose2D(0.4, -0.2, -math.pi + 0.1))
    assert close(history.at(950_000_000, tol), Pose2D(0.0, 0.0, math.pi - 0.1))
    assert history.at(1_150_000_000, tol) is None and history.at(850_000_000, tol) is None
    assert OdomHistory().at(1, tol) is None


def test_the_odometry_history_keeps_two_seconds_and_restarts_when_time_goes_back():
    history = OdomHistory()
    for k in range(101):                                   # 4 s at 25 Hz
        history.add(k * 40_000_000, Pose2D(k * 0.01, 0.0, 0.0))
    assert history.at(1_000_000_000, 0) is None              # older than 2 s: dropped
    assert close(history.at(3_000_000_000, 0), Pose2D(0.75, 0.0, 0.0), 1e-12)
    history.add(40_000_000, Pose2D(9.0, 9.0, 0.0))           # a replay from the start
    assert history.at(3_000_000_000, 0) is None
    assert close(history.at(40_000_000, 0), Pose2D(9.0, 9.0, 0.0))


def test_the_path_takes_poses_apart_in_distance_or_heading_and_keeps_the_newest():
    trail = PathTrail(max_poses=5, min_spacing=0.05, min_turn=0.05)
    assert trail.add(Pose2D(0.0, 0.0, 0.0), 'map', STAMP)
    assert not trail.add(Pose2D(0.03, 0.02, 0.04), 'map', STAMP)     # noise while standing
    assert trail.add(Pose2D(0.0, 0.0, 0.06), 'map', STAMP)           # turning in place
    assert trail.add(Pose2D(0.05, 0.0, 0.06), 'map', STAMP)
    assert not trail.add(Pose2D(0.05, 0.0, 0.06 + 2 * math.pi), 'map', STAMP)   # same heading
    for k in range(2, 10):
        trail.add(Pose2D(0.06 * k, 0.0, 0.06), 'map', STAMP)
    msg = trail.message('map', STAMP)
    assert isinstance(msg, PathMsg) and msg.header.frame_id == 'map' and len(trail) == 5
    assert [round(p.pose.position.x, 9) for p in msg.poses] == [0.3, 0.36, 0.42, 0.48, 0.54]
    assert all(p.header.frame_id == 'map' for p in msg.poses)
    q = msg.poses[-1].pose.orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(0.06)


def test_the_controller_status_gives_the_level_the_mode_and_the_goal():
    view = status(WARN, 'forward', (1.5, -2.25, 0.5))
    assert view == ControllerView(WARN, 'forward', Pose2D(1.5, -2.25, 0.5))
    assert status(OK, 'idle', None).goal is None


def test_the_markers_show_the_truck_its_mode_and_the_goal_in_map():
    truck = Pose2D(3.0, 3.0, 0.5)
    out = markers(FOOTPRINT, 'map', STAMP, truck, status(ERROR, 'stopped: stale pose',
                                                         (0.0, 0.0, math.pi)))
    by_ns = {m.ns: m for m in out.markers}
    assert set(by_ns) == {'footprint', 'mode', 'goal', 'goal_footprint'}
    assert all(m.header.frame_id == 'map' and m.action == Marker.ADD for m in out.markers)
    outline = by_ns['footprint']
    assert outline.type == Marker.LINE_STRIP and outline.pose.position.x == 3.0
    assert [(p.x, p.y) for p in outline.points] == FOOTPRINT.corners()
    red = COLOURS[ERROR]
    assert (outline.color.r, outline.color.g, outline.color.b) == pytest.approx(red)
    assert by_ns['mode'].text == 'stopped: stale pose' and by_ns['mode'].pose.position.z > 0
    arrow = by_ns['goal']
    assert arrow.type == Marker.ARROW and 2 * math.atan2(arrow.pose.orientation.z,
                                                         arrow.pose.orientation.w) == (
        pytest.approx(math.pi))


def test_without_a_goal_its_markers_are_deleted_and_without_a_pose_no_truck_is_drawn():
    out = markers(FOOTPRINT, 'map', STAMP, Pose2D(0.0, 0.0, 0.0), status(OK, 'idle', None))
    actions = {m.ns: m.action for m in out.markers}
    assert actions == {'footprint': Marker.ADD, 'mode': Marker.ADD,
                       'goal': Marker.DELETE, 'goal_footprint': Marker.DELETE}
    before = markers(FOOTPRINT, 'map', STAMP, None, None)
    assert {m.ns for m in before.markers} == {'goal', 'goal_footprint'}
    grey = markers(FOOTPRINT, 'map', STAMP, Pose2D(0.0, 0.0, 0.0), None).markers[1]
    assert grey.text == 'no controller_status'


def test_a_transform_is_the_child_pose_in_the_parent():
    msg = transform_message('map', 'odom', Pose2D(1.0, -2.0, -math.pi / 2), STAMP)
    assert (msg.header.frame_id, msg.child_frame_id, msg.header.stamp) == ('map', 'odom', STAMP)
    t, r = msg.transform.translation, msg.transform.rotation
    assert (t.x, t.y, t.z) == (1.0, -2.0, 0.0)
    assert (r.x, r.y) == (0.0, 0.0) and 2 * math.atan2(r.z, r.w) == pytest.approx(-math.pi / 2)


def rviz_topics(config: dict) -> set[tuple[str, str]]:
    """(display or tool class, topic) of every topic an rviz config names."""
    manager = config['Visualization Manager']
    return {(item['Class'].split('/')[-1], item['Topic']['Value'])
            for item in manager['Displays'] + manager['Tools'] if 'Topic' in item}


# Relative: rviz2 started in a truck's namespace (the launch file's) shows that truck.
RVIZ_TOPICS = {('Pose', 'pose'), ('PoseWithCovariance', 'pose_with_covariance'),
               ('Path', 'driven_path'), ('MarkerArray', 'markers'), ('Pose', 'goal_pose'),
               ('SetGoal', 'goal_pose'), ('Odometry', 'odom')}


def test_the_rviz_config_shows_every_output_in_map():
    config = yaml.safe_load(RVIZ.read_text())
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'map'
    assert rviz_topics(config) == RVIZ_TOPICS
    assert 'rviz_default_plugins/TF' in [d['Class'] for d in manager['Displays']]
    assert all(d['Enabled'] and d['Value'] for d in manager['Displays'])
    namespaces = next(d['Namespaces'] for d in manager['Displays']
                      if d['Class'] == 'rviz_default_plugins/MarkerArray')
    drawn = markers(FOOTPRINT, 'map', STAMP, Pose2D(0.0, 0.0, 0.0),
                    status(OK, 'forward', (1.0, 1.0, 0.0)))
    assert set(namespaces) == {m.ns for m in drawn.markers}


def test_rvizs_enclave_grants_what_the_config_loads():
    """The displays' topics and the goal tool's; no other tool that publishes."""
    config = yaml.safe_load(RVIZ.read_text())
    tools = {t['Class'] for t in config['Visualization Manager']['Tools']}
    assert tools == {f'rviz_default_plugins/{t}' for t in (
        'MoveCamera', 'Select', 'FocusCamera', 'Measure', 'SetGoal')}   # no Publish Point etc.
    (rviz,) = [s for s in truck_enclaves('/truck1', ['rviz']) if s.node == 'rviz']
    shown = {topic for kind, topic in rviz_topics(config) if kind != 'SetGoal'}
    assert set(rviz.grants.subscribe) == shown | {'/tf', '/tf_static', '/parameter_events'}
    assert set(rviz.grants.publish) == {'goal_pose'}
