"""Which params-file entry a real node takes, and `params_file.node_params` agreeing with it.

rcl parses every `--params-file` (and every `-p`, into the `/**` entry) into one list of node
keys, a key seen before keeping its place; rclpy applies the keys that match the node in that
order, the later winning (sources cited in test/test_launch_file.py). The NAV200 driver logs
the port it was given, which makes it the witness.
"""
from __future__ import annotations

from pathlib import Path

from process_harness import Processes, tool
import pytest

from forklift_nav.params.params_file import default_params_file, node_params

SHIPPED_PORT = '/dev/nav200'


def _driver_port(processes: Processes, *ros_args: str) -> str:
    driver = processes.launch([tool('nav200_driver'), '--ros-args', *ros_args],
                              label='nav200_driver')
    driver.wait_until(lambda: 'NAV200 on ' in driver.output(), 'the driver to start', 30.0)
    assert driver.stop() == 0, driver.output()
    return driver.output().split('NAV200 on ', 1)[1].split()[0]


def _file(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.dds
def test_a_p_value_loses_against_the_shipped_section(processes: Processes):
    assert _driver_port(processes, '--params-file', str(default_params_file()),
                        '-p', 'port:=/tmp/elsewhere') == SHIPPED_PORT


@pytest.mark.dds
def test_a_second_file_keyed_by_the_full_name_wins(processes: Processes, tmp_path: Path):
    second = _file(tmp_path, 'port.yaml', '/t_prec/nav200_driver:\n'
                   '  ros__parameters: {port: /tmp/t_prec_nav200}\n')
    port = _driver_port(processes, '-r', '__ns:=/t_prec', '--params-file',
                        str(default_params_file()), '--params-file', str(second))
    assert port == '/tmp/t_prec_nav200'


@pytest.mark.dds
@pytest.mark.parametrize('text, expected', [
    # File order decides, not how specific a key is: rclpy enforces no precedence.
    ('/nav200_driver:\n  ros__parameters: {port: /tmp/by_name}\n'
     '/**:\n  ros__parameters: {port: /tmp/by_wildcard}\n', '/tmp/by_wildcard'),
    ('/**:\n  ros__parameters: {port: /tmp/by_wildcard}\n'
     'nav200_driver:\n  ros__parameters: {port: /tmp/by_name}\n', '/tmp/by_name'),
    ('/*:\n  ros__parameters: {port: /tmp/one_token}\n', '/tmp/one_token'),
])
def test_node_params_reads_a_file_as_rclpy_does(processes: Processes, tmp_path: Path,
                                               text: str, expected: str):
    path = _file(tmp_path, 'order.yaml', text)
    assert node_params('nav200_driver', path)['port'] == expected
    assert _driver_port(processes, '--params-file', str(path)) == expected


def test_node_params_matches_keys_by_namespace(tmp_path: Path):
    path = _file(tmp_path, 'ns.yaml', '/*:\n  ros__parameters: {a: 1}\n'
                 '/**/drv:\n  ros__parameters: {b: 2}\n'
                 'fleet:\n  truck1:\n    drv:\n      ros__parameters: {c: 3}\n'
                 '/other/drv:\n  ros__parameters: {d: 4}\n')
    assert node_params('drv', path) == {'a': 1, 'b': 2}
    assert node_params('drv', path, '/fleet/truck1') == {'b': 2, 'c': 3}
    assert node_params('drv', path, 'other') == {'b': 2, 'd': 4}


@pytest.mark.dds
def test_a_partial_file_changes_only_what_it_sets_on_a_node(processes: Processes,
                                                           tmp_path: Path):
    gains = _file(tmp_path, 'gains.yaml',
                  '/**/configuration_controller:\n  ros__parameters: {k_v1: 0.3}\n')
    controller = processes.launch([tool('configuration_controller'), '--ros-args',
                                   '--params-file', str(gains)], label='controller')
    controller.wait_until(lambda: 'waiting for' in controller.output(),
                          'the controller to start', 30.0)
    assert 'robust law, k_v1=0.3, k_v2=5.0, T=0.125 s' in controller.output()
    assert controller.stop() == 0, controller.output()
