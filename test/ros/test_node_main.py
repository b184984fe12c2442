"""`ros.node_main.run_command`: a tool's node, its exit code, and Ctrl-C at any moment."""
from __future__ import annotations

import pytest
import rclpy
from rclpy.node import Node
from std_srvs.srv import Trigger

from forklift_nav.ros.node_main import run_command


def test_ctrl_c_while_a_tool_waits_for_a_service_is_exit_130() -> None:
    """The SIGINT handler of rclpy shuts the context down under the wait: no traceback."""
    def body(node: Node) -> int:
        client = node.create_client(Trigger, 'nobody/cancel')
        rclpy.shutdown(context=node.context)       # what the SIGINT handler does
        client.service_is_ready()                  # raises: the context is invalid
        return 0

    assert run_command('node_main_test', [], body) == 130


def test_a_tools_own_error_is_not_taken_for_ctrl_c() -> None:
    def body(_node: Node) -> int:
        raise ValueError('a bug')

    with pytest.raises(ValueError, match='a bug'):
        run_command('node_main_test', [], body)
