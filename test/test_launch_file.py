"""The launch file parses and names only executables the package installs.

launch_ros is not in the wheel environment; where it is (apt), the description is built too.
"""
import ast
from pathlib import Path
import re

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'forklift.launch.py'


def console_scripts() -> set[str]:
    text = (ROOT / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = forklift_nav\.[\w.]+:main'", text))


def test_the_launch_file_parses_and_names_installed_executables():
    tree = ast.parse(LAUNCH.read_text())
    named = {node.args[0].value for node in ast.walk(tree)
             if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'node'
             and node.args and isinstance(node.args[0], ast.Constant)}
    assert named == {'plant_simulator', 'nav200_driver', 'plc_bridge',
                     'configuration_controller'}
    assert named <= console_scripts()


def test_the_launch_description_builds_where_launch_ros_exists():
    pytest.importorskip('launch_ros')
    import importlib.util

    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
    try:
        get_package_share_directory('forklift_nav')
    except (PackageNotFoundError, OSError):
        pytest.skip('forklift_nav is not installed in an ament prefix')
    spec = importlib.util.spec_from_file_location('forklift_launch', LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.generate_launch_description().entities
