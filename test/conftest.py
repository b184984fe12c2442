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

from forklift_nav.ros import transport  # no rclpy in it either

# Set before any test imports rclpy. A domain per pytest process keeps concurrent runs apart
# (valid Linux domain ids are 0..101); a pytest-xdist worker takes the next ones after its
# session's, since it inherits the session's environment.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
if (worker := os.environ.get('PYTEST_XDIST_WORKER', '')).startswith('gw'):
    os.environ['ROS_DOMAIN_ID'] = str(1 + (int(os.environ['ROS_DOMAIN_ID']) + int(worker[2:]))
                                      % 100)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
# The transport of the package's own processes (forklift_nav.ros.node_main.init), for the
# tests' nodes too: UDP on the loopback, never Fast DDS's shared memory.
transport.configure(os.environ)


def _fast_dds_segments() -> set[Path]:
    return {p for p in Path('/dev/shm').glob('*') if 'fastrtps' in p.name or 'fastdds' in p.name}


@pytest.fixture(scope='session', autouse=True)
def no_shared_memory_left() -> Iterator[None]:
    """Fast DDS segments that the session's processes made are removed at its end.

    The package's transport makes none (test/ros/test_transport.py); a crashed Fast DDS
    process of another profile would leave its own, and they are this session's to clean.
    """
    before = _fast_dds_segments()
    yield
    for path in _fast_dds_segments() - before:
        path.unlink(missing_ok=True)


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[Processes]:
    """Console scripts started by a test, all stopped at its teardown."""
    started = Processes(tmp_path)
    yield started
    started.stop_all()
