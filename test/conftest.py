"""Test-wide settings: every run gets its own DDS domain and stays on this machine.

Test modules live in folders named after the package's rooms; the shared helpers
(`ros_harness`, `process_harness`, `bag_fixtures`, `kinematic_loop`, `manual_clock`) live here,
in test/, which pytest puts on sys.path with this conftest (rootdir-based "prepend" import
mode, no __init__.py files: the standard library owns the name `test`, and every test file's
name is unique).
"""
from collections.abc import Iterator
import os
from pathlib import Path

from process_harness import Processes  # no rclpy in it: safe before the settings below
import pytest

# Set before any test imports rclpy. A domain per pytest process keeps concurrent runs apart
# (valid Linux domain ids are 0..101).
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
# The transport of the package's own processes (forklift_nav.ros.node_main.init), for the
# tests' nodes too: Fast DDS's shared memory stalls Python publishers now and then.
os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[Processes]:
    """Console scripts started by a test, all stopped at its teardown."""
    started = Processes(tmp_path)
    yield started
    started.stop_all()
