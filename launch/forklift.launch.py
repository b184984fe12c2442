"""Launch the forklift graph where launch_ros exists (a full ROS 2 Jazzy install).

    ros2 launch forklift_nav forklift.launch.py                    # simulated truck
    ros2 launch forklift_nav forklift.launch.py namespace:=truck1  # under /truck1
    ros2 launch forklift_nav forklift.launch.py rviz:=true         # and rviz2 (installed apart)
    ros2 launch forklift_nav forklift.launch.py sim:=false params_file:=/etc/forklift.yaml

The same graph as the `bringup` command: plant simulator (unless sim:=false), NAV200 driver,
PLC bridge, configuration controller and forklift_visualizer (for rviz2), all with one params
file, in `namespace`. With the simulator the driver and the bridge open its ptys,
`/tmp/forklift_nav/<namespace or default>/nav200` and `plc`, as bringup's; without it, the
ports of the params file. `use_sim_time:=true` is for nodes run against a bag played with /clock
(`bag_play --clock`); the simulator here runs in real time and publishes no /clock. The
simulated graph stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set), so
that a demo never reaches a real truck on the same network.

Why every node gets a namespace, even the root one: launch_ros writes a node's dict parameters
to a temporary params file keyed by the node's fully qualified name when the node has a name
and a namespace, and keyed `/**` otherwise (launch_ros/actions/node.py,
`Node._create_params_file_from_dict`). rcl merges all params files into one list of node keys,
an existing key keeping its place (rcl_yaml_param_parser `find_node`), and rclpy applies the
keys that match the node in that order, the later winning (rclpy node.cpp
`_populate_node_parameters_from_rcl_params`). A `/**` key merges into the shipped file's `/**`,
which comes before `/**/nav200_driver`, so the shipped `/dev/nav200` would win; the fully
qualified key is new, comes last and wins. `graph` is plain Python, without launch, so that the
tests start the executables with exactly these arguments (test/test_launch_file.py).
"""
import os
from typing import Any, NamedTuple

SIM_DIR = '/tmp/forklift_nav'       # the simulator's pty links, one folder per namespace
FLAGS = {'true': True, '1': True, 'false': False, '0': False}   # as launch's conditions read them


# No dataclass: launch loads this file as a module it does not register in sys.modules.
class NodeSpec(NamedTuple):
    """One node of the graph: its executable (also its name) and this launch's values."""

    executable: str
    overrides: dict[str, Any]


def flag(name: str, text: str) -> bool:
    """A true/false launch argument (true, false, 1 or 0), or ValueError naming it."""
    try:
        return FLAGS[text.strip().lower()]
    except KeyError:
        raise ValueError(f'launch argument {name} must be true or false, not {text!r}') from None


def sim_ports(namespace: str) -> dict[str, str]:
    """The simulator's NAV200 and PLC links for a namespace, where bringup puts them."""
    folder = os.path.join(SIM_DIR, namespace.strip('/') or 'default')
    return {'nav200': os.path.join(folder, 'nav200'), 'plc': os.path.join(folder, 'plc')}


def graph(sim: bool, namespace: str, use_sim_time: bool) -> list[NodeSpec]:
    """The nodes, each with the values it gets beside the params file."""
    common = {'use_sim_time': use_sim_time}
    ports = sim_ports(namespace)
    nodes = [NodeSpec('plant_simulator', {**common, 'nav200_link': ports['nav200'],
                                          'plc_link': ports['plc']})] if sim else []
    nodes += [NodeSpec('nav200_driver', {**common, **({'port': ports['nav200']} if sim else {})}),
              NodeSpec('plc_bridge', {**common, **({'port': ports['plc']} if sim else {})}),
              NodeSpec('configuration_controller', common),
              NodeSpec('forklift_visualizer', common)]
    return nodes


def generate_launch_description():
    """The launch description of the forklift graph, with the simulator unless sim:=false."""
    from ament_index_python.packages import get_package_share_directory
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
    from launch.conditions import IfCondition
    from launch.substitutions import EnvironmentVariable, LaunchConfiguration
    from launch_ros.actions import Node

    from launch import LaunchDescription

    def nodes(context):
        namespace = LaunchConfiguration('namespace').perform(context)
        params_file = LaunchConfiguration('params_file').perform(context)
        specs = graph(flag('sim', LaunchConfiguration('sim').perform(context)), namespace,
                      flag('use_sim_time', LaunchConfiguration('use_sim_time').perform(context)))
        # namespace= always (also ''): see the module docstring for why.
        return [Node(package='forklift_nav', executable=spec.executable, name=spec.executable,
                     namespace=namespace, output='screen',
                     parameters=[params_file, spec.overrides]) for spec in specs]

    share = get_package_share_directory('forklift_nav')
    rviz = Node(package='rviz2', executable='rviz2', output='screen',
                arguments=['-d', os.path.join(share, 'rviz', 'forklift_nav.rviz')],
                condition=IfCondition(LaunchConfiguration('rviz')))

    default_params = os.path.join(share, 'config', 'forklift_nav.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameters of every node'),
        DeclareLaunchArgument('sim', default_value='true',
                              description='run the plant simulator and use its ports'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and topic, e.g. truck1'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='nodes follow /clock (a bag played with --clock)'),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE',
                               EnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                                   default_value='LOCALHOST'),
                               condition=IfCondition(LaunchConfiguration('sim'))),
        DeclareLaunchArgument('rviz', default_value='false',
                              description='start rviz2 with share/forklift_nav/rviz'),
        OpaqueFunction(function=nodes),
        rviz,
    ])
