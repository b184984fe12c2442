"""`colcon build` and `ros2 run` as on the truck.

The package builds as ros.ament_python, every executable resolves the way `ros2 run` resolves
it, and the controller starts with the installed params file.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import shutil

from process_harness import BIN, Processes, ros_args, run_tool
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = ['nav200_driver', 'configuration_controller', 'plc_bridge', 'plant_simulator',
               'forklift_visualizer', 'send_goal', 'bag_record', 'bag_play', 'bringup']
# What ros2cli does (ros2pkg get_executable_paths + ros2run get_executable_path).
RESOLVE = '''
import json, os, sys
from ament_index_python.packages import get_package_prefix, get_package_share_directory
prefix = get_package_prefix('forklift_nav')
base = os.path.join(prefix, 'lib', 'forklift_nav')
found = {}
for name in sys.argv[1:]:
    found[name] = [os.path.join(d, f) for d, dirs, files in os.walk(base) for f in files
                   if f == name and os.access(os.path.join(d, f), os.X_OK)]
print(json.dumps({'found': found, 'share': get_package_share_directory('forklift_nav')}))
'''


@pytest.fixture(scope='module')
def workspace(tmp_path_factory) -> dict:
    if not (BIN / 'colcon').exists():
        pytest.skip('colcon is not installed')
    ws = tmp_path_factory.mktemp('ws')
    (ws / 'src').mkdir()
    (ws / 'src' / 'forklift_nav').symlink_to(ROOT)
    listed = run_tool('colcon', 'list', '--base-paths', 'src', cwd=ws, timeout=120)
    assert '(ros.ament_python)' in listed.stdout, listed.stdout + listed.stderr
    build = run_tool('colcon', 'build', '--base-paths', 'src', '--build-base',
                     str(ws / 'build'), '--install-base', str(ws / 'install'), cwd=ws,
                     timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    install = ws / 'install' / 'forklift_nav'
    site = next(install.glob('lib/python3*/site-packages'))
    env = {**os.environ, 'AMENT_PREFIX_PATH': str(install),
           'PYTHONPATH': os.pathsep.join([str(site), os.environ.get('PYTHONPATH', '')])}
    resolved = run_tool('-c', RESOLVE, *EXECUTABLES, env=env)
    assert resolved.returncode == 0, resolved.stderr
    yield {'env': env, **json.loads(resolved.stdout)}
    shutil.rmtree(ws / 'build', ignore_errors=True)


def test_every_executable_resolves_as_ros2_run_finds_it(workspace):
    for name in EXECUTABLES:
        assert len(workspace['found'][name]) == 1, (name, workspace['found'][name])
    assert (Path(workspace['share']) / 'config' / 'forklift_nav.yaml').exists()
    assert (Path(workspace['share']) / 'launch' / 'forklift.launch.py').exists()
    assert (Path(workspace['share']) / 'rviz' / 'forklift_nav.rviz').exists()


@pytest.mark.dds
def test_the_controller_starts_from_the_install_with_the_shipped_params(
        workspace: dict, processes: Processes) -> None:
    (exe,) = workspace['found']['configuration_controller']
    params = Path(workspace['share']) / 'config' / 'forklift_nav.yaml'
    controller = processes.launch([exe, *ros_args(params_file=params)], env=workspace['env'])
    controller.wait_until(lambda: 'waiting for' in controller.output(),
                          'the controller to start', 30.0)
    assert 'robust law, k_v1=0.9, k_v2=5.0, T=0.125 s' in controller.output()
    assert controller.stop(timeout=10.0) == 0, controller.output()


# --- what the truck needs installed ---------------------------------------------------------

NO_ROSBAGS = '''
import importlib, sys
class NoRosbags:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] == 'rosbags':
            raise ImportError(f'No module named {name!r}')
sys.meta_path.insert(0, NoRosbags())
for module in sys.argv[1:]:
    importlib.import_module(module)
print('imported', len(sys.argv) - 1)
'''
WITHOUT_ROSBAGS = ['nodes.nav200_driver', 'nodes.plc_bridge', 'nodes.configuration_controller',
                   'nodes.plant_simulator', 'tools.send_goal', 'tools.bringup',
                   'tools.scenario_cli', 'tools.replay_cli']


def test_the_nodes_start_without_rosbags():
    """Only the bag tools need rosbags; replay_cli imports it once it runs, and says so."""
    done = run_tool('-c', NO_ROSBAGS, *(f'forklift_nav.{m}' for m in WITHOUT_ROSBAGS))
    assert done.returncode == 0 and f'imported {len(WITHOUT_ROSBAGS)}' in done.stdout, (
        done.stderr)


@pytest.mark.parametrize('tool', ['bag_record', 'bag_play'])
def test_the_bag_tools_without_rosbags_say_so_in_one_line(tool: str):
    script = NO_ROSBAGS.split('for module')[0] + (
        f'from forklift_nav.nodes.bag_tools import {tool}\nsys.exit({tool}())\n')
    done = run_tool('-c', script)
    assert done.returncode == 2
    assert done.stderr.count('\n') == 1 and 'rosbags' in done.stderr, done.stderr


def test_package_xml_names_what_rosdep_installs_on_noble():
    import xml.etree.ElementTree as ET

    package = ET.parse(ROOT / 'package.xml').getroot()
    exec_depends = {e.text for e in package.iter('exec_depend')}
    assert {'launch', 'launch_ros', 'rclpy', 'python3-numpy', 'python3-serial'} <= exec_depends
    # A pip key would make rosdep run pip on Noble's externally managed Python.
    assert not any(key.endswith('-pip') for key in exec_depends)
    assert {e.text for e in package.iter('test_depend')} >= {'python3-pytest',
                                                            'python3-pytest-timeout'}
