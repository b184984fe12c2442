"""`send_goal X Y THETA [--frame map] [--degrees] [--wait] [--timeout S] [--cancel]`.

Publishes one `geometry_msgs/PoseStamped` on `goal_pose` (reliable, volatile, like
`ros2 topic pub --once`, which it stands in for where there is no ros2 CLI), after waiting for
the controller's subscription. With `--wait` it follows `controller_status` and exits 0 once the
goal is reached, 1 on a refused goal, a fault that lasts `--fault-grace` seconds (5), or the
timeout (a fault that clears sooner is reported and waited out: after one late pose the truck
stops, and drives on once its poses have agreed with its wheels for
`pose_check.recovery_time`, 1 s).
`--cancel` sends the empty-frame goal that stops the truck. Remap or namespace it like any node:
`send_goal 1 2 0 --ros-args -r __ns:=/truck1`.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile

from forklift_nav.core.geometry import Pose2D
from forklift_nav.ros.messages import pose_message
from forklift_nav.ros.node_main import run_command, split_ros_args
from forklift_nav.tools.cli import finite, OneLineParser, positive


def build_parser() -> argparse.ArgumentParser:
    """The command line of `send_goal`."""
    parser = OneLineParser(prog='send_goal', description=__doc__.splitlines()[0])
    parser.add_argument('x', type=finite, nargs='?', help='[m]')
    parser.add_argument('y', type=finite, nargs='?', help='[m]')
    parser.add_argument('theta', type=finite, nargs='?', help='heading [rad, or deg]')
    parser.add_argument('--frame', default='map')
    parser.add_argument('--degrees', action='store_true', help='THETA is in degrees')
    parser.add_argument('--wait', action='store_true', help='wait until reached')
    parser.add_argument('--timeout', type=positive, default=120.0,
                        help='[s] for --wait, and at most 10 s for the controller to be seen')
    parser.add_argument('--fault-grace', type=positive, default=5.0,
                        help='[s] a fault lasting this long ends --wait with exit code 1')
    parser.add_argument('--cancel', action='store_true', help='stop the truck instead')
    return parser


def goal_message(x: float, y: float, theta: float, frame: str, node: Node) -> PoseStamped:
    """The PoseStamped that rviz2's "2D Goal Pose" would send."""
    return pose_message(Pose2D(x, y, theta), frame, node.get_clock().now().to_msg())


def send(args: argparse.Namespace, node: Node) -> int:
    """Publish the goal; with --wait, follow the status until an outcome."""
    statuses: list[DiagnosticStatus] = []
    node.create_subscription(DiagnosticStatus, 'controller_status', statuses.append, 10)
    publisher = node.create_publisher(PoseStamped, 'goal_pose', QoSProfile(depth=10))
    deadline = time.monotonic() + min(args.timeout, 10.0)
    while publisher.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            print('send_goal: no subscriber on goal_pose (is configuration_controller up?)',
                  file=sys.stderr)
            return 1
        rclpy.spin_once(node, timeout_sec=0.05)
    before = _counters(node, statuses)
    theta = math.radians(args.theta) if args.degrees else args.theta
    msg = goal_message(args.x, args.y, theta, '' if args.cancel else args.frame, node)
    publisher.publish(msg)
    what = 'cancel' if args.cancel else f'goal ({args.x}, {args.y}, {theta:.4f} rad)'
    print(f'send_goal: sent {what} in frame {msg.header.frame_id!r}', flush=True)
    if not args.wait:
        end = time.monotonic() + 0.5       # let the reliable sample go out
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return 0
    return wait_for_outcome(node, statuses, before, args.timeout, args.fault_grace)


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _counters(node: Node, statuses: list[DiagnosticStatus]) -> tuple[int, int] | None:
    """(goals accepted, goals refused) of the controller before our goal, if it reports."""
    end = time.monotonic() + 3.0
    while time.monotonic() < end and not statuses:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not statuses:
        return None
    values = _values(statuses[-1])
    statuses.clear()
    return int(values['goals_accepted']), int(values['goals_refused'])


def wait_for_outcome(node: Node, statuses: list[DiagnosticStatus],
                     before: tuple[int, int] | None, timeout: float,
                     fault_grace: float = 5.0) -> int:
    """0 once our goal is reached; 1 if it is refused, a fault stops the truck, or time is up.

    `before` are the controller's goal counters from before the goal was sent; without them
    (no status heard yet) the goal counts as taken once the controller is seen working on one.
    """
    deadline = time.monotonic() + timeout
    accepted = False
    fault_since: float | None = None
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
        while statuses:
            status = statuses.pop(0)
            values = _values(status)
            if before is None:
                refused = values['mode'] in ('idle', 'reached') and values['last_refusal']
                taken = values['mode'] not in ('idle', 'reached')
            else:
                refused = int(values['goals_refused']) > before[1]
                taken = int(values['goals_accepted']) > before[0]
            if refused and not accepted:
                print(f"send_goal: {values['last_refusal']}", file=sys.stderr)
                return 1
            accepted = accepted or taken
            if not accepted:
                continue
            if status.level == DiagnosticStatus.ERROR:
                if fault_since is None:
                    fault_since = time.monotonic()
                    print(f"send_goal: fault: {values['fault']}", file=sys.stderr)
                if time.monotonic() - fault_since >= fault_grace:
                    return 1
                continue
            if fault_since is not None:
                print('send_goal: fault cleared', file=sys.stderr)
                fault_since = None
            if values['mode'] == 'reached':
                print(f"send_goal: reached, distance {float(values['distance_error']):.4f} m, "
                      f"heading error {float(values['heading_error']):.4f} rad", flush=True)
                return 0
    print(f'send_goal: not reached within {timeout:g} s', file=sys.stderr)
    return 1


def main(argv: list[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav send_goal`."""
    mine, ros_args = split_ros_args(argv)
    parser = build_parser()
    args = parser.parse_args(mine)
    if not args.cancel and None in (args.x, args.y, args.theta):
        parser.error('give X Y THETA (or --cancel)')
    return run_command('send_goal', ros_args, lambda node: send(args, node))

if __name__ == '__main__':
    sys.exit(main())
