"""`ros2 launch forklift_nav forklift.launch.py`, run the way launch_ros runs it.

launch_ros is not in the wheel environment, so `launch_ros_command` builds what launch_ros
(branch jazzy) builds for each `Node` of the launch file, read from its source:

- `launch_ros/actions/node.py`, `Node.__init__`: `[executable, '--ros-args',
  *ros_arguments, '--ros-args', '-r', '__node:=<name>']` (`ros_arguments` given, then the
  arguments launch_ros reserves, a name being given);
- `Node._perform_substitutions`: with a namespace, `-r __ns:=<ns>`, the namespace made absolute
  (`launch_ros/utilities/namespace_utils.py`, `prefix_namespace` then
  `make_namespace_absolute`: '' becomes '/'); then for each entry of `parameters`, in order,
  `--params-file PATH`; a dict is first written by `Node._create_params_file_from_dict` to a
  temporary `launch_params_*` file as `yaml.dump({key: {'ros__parameters': dict}},
  default_flow_style=False)`, `key` being the node's fully qualified name if it has a name and a
  namespace (`is_node_name_fully_specified`), else `/**`.

Then the real executables start with exactly those arguments and files. Which params-file
entry wins is rcl's and rclpy's business (rcl 9.2 `rcl/src/rcl/arguments.c`: every
`--params-file` is parsed, in order, into one `rcl_params_t`; `rcl_yaml_param_parser/src/
parse.c` `find_node`: a node key already seen keeps its place, a new one is appended; rclpy
jazzy `rclpy/src/rclpy/node.cpp` `_populate_node_parameters_from_rcl_params`: the keys that
match the node apply in that order, a later value replacing an earlier one). So a `/**` dict
merges into the shipped file's `/**`, which comes before `/**/nav200_driver`: the shipped port
wins. The launch file therefore gives every node a namespace, and its dict a fully qualified
key, which is appended and wins.
"""
from __future__ import annotations

import ast
from collections.abc import Iterator
import importlib.util
from pathlib import Path
import re
from types import ModuleType

from geometry_msgs.msg import PoseStamped
from process_harness import Processes, run_tool, tool
import pytest
from ros_harness import namespace as unique_namespace
from ros_harness import RosTestNode
from sensor_msgs.msg import JointState
import yaml

from forklift_nav.params.params_file import default_params_file, node_params
from forklift_nav.tools.graph_spec import graph, NodeSpec, sim_ports
from forklift_nav.tools.sros2_policy import enclave_path

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'forklift.launch.py'


def load_launch_file() -> ModuleType:
    """The launch file as launch loads it: a module that is not in sys.modules."""
    spec = importlib.util.spec_from_file_location('forklift_launch', LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


launch_file = load_launch_file()


def console_scripts() -> set[str]:
    text = (ROOT / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = forklift_nav\.[\w.]+:main'", text))


def launch_ros_command(spec, namespace: str | None, params_file: Path,
                       tmp: Path) -> tuple[list[str], Path]:
    """What launch_ros runs for one of the launch file's nodes, and the file it writes.

    That is `Node(name=spec.executable, namespace=namespace, parameters=[params_file,
    spec.overrides])`; namespace=None is a Node without one (as the launch file had it).
    """
    name = spec.executable
    ns = '/' if namespace is None else '/' + namespace.strip('/')
    cmd = [tool(name), '--ros-args', '--enclave', enclave_path(ns, name),
           '--ros-args', '-r', f'__node:={name}']
    key = '/**'
    if namespace is not None:
        cmd += ['-r', f'__ns:={ns}']
        key = ('' if ns == '/' else ns) + '/' + name
    dict_file = tmp / f'launch_params_{name}'
    with dict_file.open('w') as h:
        yaml.dump({key: {'ros__parameters': spec.overrides}}, h, default_flow_style=False)
    cmd += ['--params-file', str(params_file), '--params-file', str(dict_file)]
    return cmd, dict_file


def spec_of(executable: str, namespace: str, sim: bool = True) -> NodeSpec:
    (spec,) = [s for s in graph(sim, namespace, {'use_sim_time': False})
               if s.executable == executable]
    return spec


# --- the description, without DDS ----------------------------------------------------------

def test_the_graph_names_installed_executables_with_and_without_the_simulator():
    simulated = {s.executable for s in graph(True, '', {'use_sim_time': False})}
    assert simulated == {'plant_simulator', 'nav200_driver', 'plc_bridge',
                         'configuration_controller', 'forklift_visualizer'}
    assert simulated <= console_scripts()
    real = graph(False, 'truck1', {'use_sim_time': True})
    assert {s.executable for s in real} == simulated - {'plant_simulator'}
    # Without the simulator the ports are the params file's; use_sim_time goes to every node.
    assert all(s.overrides == {'use_sim_time': True} for s in real)


def test_the_simulators_ports_are_per_namespace_as_bringups():
    assert sim_ports('') == {'nav200': '/tmp/forklift_nav/default/nav200',
                                         'plc': '/tmp/forklift_nav/default/plc'}
    ports = sim_ports('/truck1')
    assert spec_of('plant_simulator', '/truck1').overrides['nav200_link'] == ports['nav200']
    assert spec_of('nav200_driver', '/truck1').overrides['port'] == ports['nav200']
    assert spec_of('plc_bridge', '/truck1').overrides['port'] == ports['plc']


@pytest.mark.parametrize('text, value', [('true', True), ('False', False), ('1', True),
                                         ('0', False)])
def test_flags_read_as_launch_reads_them(text: str, value: bool):
    assert launch_file.flag('sim', text) is value


def test_a_bad_flag_is_one_line_naming_it():
    with pytest.raises(ValueError, match="launch argument sim must be true or false, not 'yes'"):
        launch_file.flag('sim', 'yes')


def test_every_node_is_given_the_namespace_argument():
    """Also '' : without a namespace launch_ros keys the dict `/**`, and the shipped port wins."""
    calls = [{k.arg: ast.unparse(k.value) for k in n.keywords}
             for n in ast.walk(ast.parse(LAUNCH.read_text()))
             if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'Node']
    ours = [c for c in calls if c['package'] == "'forklift_nav'"]
    assert len(ours) == 1
    keywords = ours[0]
    assert keywords['namespace'] == 'namespace' and keywords['name'] == 'spec.executable'
    assert keywords['parameters'] == "[value('params_file'), spec.overrides]"
    assert keywords['ros_arguments'] == "['--enclave', enclave_path(ns, spec.executable)]"
    # The other one is rviz2 with the shipped config, under the namespace, in its enclave.
    (rviz,) = [c for c in calls if c['package'] != "'forklift_nav'"]
    assert rviz['executable'] == "'rviz2'" and "'forklift_nav.rviz'" in rviz['arguments']
    assert rviz['namespace'] == 'namespace'
    assert rviz['ros_arguments'] == "['--enclave', enclave_path(ns, RVIZ)]"
    names = {n.args[0].value for n in ast.walk(ast.parse(LAUNCH.read_text()))
             if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'DeclareLaunchArgument'}
    assert names == {'params_file', 'sim', 'namespace', 'use_sim_time', 'rviz', 'security',
                     'keystore'}


@pytest.fixture(scope='module')
def truck_keystore(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp('launch_keystore') / 'ks'
    out = run_tool('-m', 'forklift_nav.tools.sros2_keystore', '--keystore', str(root),
                   '--namespace', '/truck1', '--real')
    assert out.returncode == 0, out.stderr
    return root


def test_security_sets_the_three_variables_for_a_keystore_the_nodes_start_under(
        truck_keystore: Path):
    nodes = [enclave_path('/truck1', s.executable) for s in graph(False, 'truck1')]
    assert launch_file.security_environment(False, '', True, nodes) == {}
    assert launch_file.security_environment(True, str(truck_keystore), False, nodes) == {
        'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce',
        'ROS_SECURITY_KEYSTORE': str(truck_keystore)}
    for args, words in (((True, '', False, nodes), 'needs keystore:=DIR'),
                        ((True, str(truck_keystore), True, nodes), 'the wall clock'),
                        ((True, str(truck_keystore), False, [*nodes, '/truck1/rviz']),
                         '/truck1/rviz: no '),
                        ((True, str(truck_keystore), False, ['/configuration_controller']),
                         '/configuration_controller: no ')):
        with pytest.raises(ValueError, match=words):
            launch_file.security_environment(*args)


@pytest.mark.parametrize('namespace', ['', 'truck1', '/fleet/truck2'])
def test_the_dict_is_keyed_by_the_fully_qualified_name_and_wins(namespace: str,
                                                                tmp_path: Path):
    spec = spec_of('nav200_driver', namespace)
    _, dict_file = launch_ros_command(spec, namespace, default_params_file(), tmp_path)
    (key,) = yaml.safe_load(dict_file.read_text())
    assert key == '/' + '/'.join(p for p in (namespace.strip('/'), 'nav200_driver') if p)
    # The package's reading of params files (rclpy's order) agrees with the processes below.
    merged = tmp_path / 'merged.yaml'
    merged.write_text(default_params_file().read_text() + dict_file.read_text())
    assert node_params('nav200_driver', merged, namespace)['port'] == spec.overrides['port']


# --- the executables, started as launch_ros starts them --------------------------------------

@pytest.fixture
def ros() -> Iterator[RosTestNode]:
    node = RosTestNode('launch_file_test')
    yield node
    node.close()


@pytest.mark.dds
def test_launched_nodes_open_the_simulators_ports(tmp_path: Path, processes: Processes,
                                                  ros: RosTestNode):
    # A namespace of this test's own keeps its ptys apart from other runs on this machine;
    # the root namespace takes the same path through launch_ros (the test above).
    namespace = unique_namespace('launch')
    ports = sim_ports(namespace)
    started = {}
    for name in ('plant_simulator', 'nav200_driver', 'plc_bridge'):
        cmd, _ = launch_ros_command(spec_of(name, namespace), namespace, default_params_file(),
                                    tmp_path)
        started[name] = processes.launch(cmd, label=name)
    poses: list[PoseStamped] = []
    feedback: list[JointState] = []
    ros.node.create_subscription(PoseStamped, f'{namespace}/pose', poses.append, 10)
    ros.node.create_subscription(JointState, f'{namespace}/drive_feedback', feedback.append, 10)
    driver, bridge = started['nav200_driver'], started['plc_bridge']
    driver.wait_until(lambda: 'NAV200 on' in driver.output(), 'the driver to start', 30.0)
    bridge.wait_until(lambda: 'PLC link on' in bridge.output(), 'the bridge to start', 30.0)
    assert f"NAV200 on {ports['nav200']} " in driver.output()
    assert f"PLC link on {ports['plc']} " in bridge.output()
    # The ports work: fixes from the simulated NAV200, feedback frames from the simulated PLC.
    ros.spin_until(lambda: poses and feedback, 'a pose and drive feedback', 30.0)
    # Each node runs in its enclave, as the graph says once it has discovered all three.
    def enclaves() -> dict[str, str]:
        return {node: enclave for node, node_ns, enclave in
                ros.node.get_node_names_and_namespaces_with_enclaves() if node_ns == namespace}
    found = ros.spin_until(lambda: (e := enclaves()).keys() >= started.keys() and e,
                           'the three nodes in the graph', 30.0)
    assert {name: found[name] for name in started} == {
        name: f'{namespace}/{name}' for name in started}
    for process in started.values():
        assert process.stop() == 0, process.output()
        assert '/dev/nav200' not in process.output() and '/dev/ttyS0' not in process.output()


@pytest.mark.dds
def test_without_a_namespace_the_shipped_port_wins(tmp_path: Path, processes: Processes):
    """The bug the namespace fixes, shown on the real driver: its dict keyed `/**`."""
    cmd, dict_file = launch_ros_command(spec_of('nav200_driver', ''), None,
                                        default_params_file(), tmp_path)
    assert list(yaml.safe_load(dict_file.read_text())) == ['/**']
    driver = processes.launch(cmd, label='nav200_driver')
    driver.wait_until(lambda: 'NAV200 on' in driver.output(), 'the driver to start', 30.0)
    assert 'NAV200 on /dev/nav200 ' in driver.output()
    assert driver.stop() == 0, driver.output()


def test_the_launch_description_builds_where_launch_ros_exists():
    pytest.importorskip('launch_ros')
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
    try:
        get_package_share_directory('forklift_nav')
    except (PackageNotFoundError, OSError):
        pytest.skip('forklift_nav is not installed in an ament prefix')
    assert load_launch_file().generate_launch_description().entities
