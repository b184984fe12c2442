"""`operator_call {accept_pose,cancel} [--timeout S] [--ros-args ...]`: the operator's two calls.

- `accept_pose`: after a pose-check fault, once the operator has seen that the truck stands
  where the NAV200 says, the controller takes the next fix as the pose
  (`configuration_controller`'s `~/accept_pose`, std_srvs/Trigger).
- `cancel`: the controller drops its goal and stops the truck (`~/cancel`).

Its node is `operator`. On a secured graph only the enclave that `sros2_keystore --operator`
names may make these calls, for example:

    operator_call accept_pose --ros-args -r __ns:=/truck1 --enclave /truck1/operator

Exit code 0 when the controller says it did it, 1 when it refuses or is not there within
`--timeout`, 2 for a bad command line.
"""
from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.node import Node
from std_srvs.srv import Trigger

from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.ros.node_main import run_command, split_ros_args
from forklift_nav.tools.cli import OneLineParser, positive

NODE = 'operator'
SERVICES = ('accept_pose', 'cancel')


def build_parser() -> argparse.ArgumentParser:
    """The command line of `operator_call`."""
    parser = OneLineParser(prog='operator_call', description=__doc__.splitlines()[0])
    parser.add_argument('service', choices=SERVICES)
    parser.add_argument('--timeout', type=positive, default=10.0,
                        help='[s] for the controller to be seen and to answer')
    return parser


def call(args: argparse.Namespace, node: Node) -> int:
    """Call the controller's service once it is there; the exit code."""
    client = node.create_client(Trigger, f'{CONTROLLER.node}/{args.service}')
    deadline = time.monotonic() + args.timeout
    while not client.service_is_ready():
        if time.monotonic() > deadline:
            print(f'operator_call: no {client.srv_name} within {args.timeout:g} s (is '
                  'configuration_controller up?)', file=sys.stderr)
            return 1
        rclpy.spin_once(node, timeout_sec=0.05)
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future,
                                     timeout_sec=max(deadline - time.monotonic(), 0.1))
    reply = future.result()
    if reply is None:
        print(f'operator_call: {client.srv_name} did not answer', file=sys.stderr)
        return 1
    print(f'operator_call: {client.srv_name}: {reply.message}', flush=True)
    return 0 if reply.success else 1


def main(argv: list[str] | None = None) -> int:
    """Entry point of `ros2 run forklift_nav operator_call`."""
    mine, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(mine)
    return run_command(NODE, ros_args, lambda node: call(args, node))

if __name__ == '__main__':
    sys.exit(main())
