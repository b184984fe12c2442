"""Launch the forklift graph where launch_ros exists (a full ROS 2 Jazzy install).

    ros2 launch forklift_nav forklift.launch.py                    # simulated truck
    ros2 launch forklift_nav forklift.launch.py namespace:=truck1  # under /truck1
    ros2 launch forklift_nav forklift.launch.py rviz:=true         # and rviz2 (installed apart)
    ros2 launch forklift_nav forklift.launch.py sim:=false params_file:=/etc/forklift.yaml
    ros2 launch forklift_nav forklift.launch.py sim:=false namespace:=truck1 \
        security:=true keystore:=/etc/forklift/keystore                 # under SROS2, Enforce

The same graph as the `bringup` command: plant simulator (unless sim:=false), NAV200 driver,
PLC bridge, configuration controller and forklift_visualizer (for rviz2), all with one params
file, in `namespace`. With the simulator the driver and the bridge open its ptys,
`/tmp/forklift_nav/<namespace or default>/nav200` and `plc`, as bringup's; without it, the
ports of the params file. `use_sim_time:=true` is for nodes run against a bag played with /clock
(`bag_play --clock`); the simulator here runs in real time and publishes no /clock. The
simulated graph stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set), so
that a demo never reaches a real truck on the same network.

Every node runs in its own enclave, `--enclave <namespace>/<node>` (rviz2's node is `rviz`),
which is what its certificate and permissions in an `sros2_keystore` keystore are made for.
`security:=true` sets ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce and
ROS_SECURITY_KEYSTORE (`keystore:=`, else the variable's value) for every node, after checking
each enclave it will start as Fast DDS will (`sros2_keystore.verify_keystore`); a secured graph
runs on the wall clock, so not with `use_sim_time:=true`.

Why every node gets a namespace, even the root one: launch_ros writes a node's dict parameters
to a temporary params file keyed by the node's fully qualified name when the node has a name
and a namespace, and keyed `/**` otherwise (launch_ros/actions/node.py,
`Node._create_params_file_from_dict`). rcl merges all params files into one list of node keys,
an existing key keeping its place (rcl_yaml_param_parser `find_node`), and rclpy applies the
keys that match the node in that order, the later winning (rclpy node.cpp
`_populate_node_parameters_from_rcl_params`). A `/**` key merges into the shipped file's `/**`,
which comes before `/**/nav200_driver`, so the shipped `/dev/nav200` would win; the fully
qualified key is new, comes last and wins. The graph is `forklift_nav.tools.graph_spec`'s, as
bringup's, plain Python, so that the tests start the executables with exactly these arguments
(test/test_launch_file.py).
"""
import os
from pathlib import Path

from forklift_nav.tools.graph_spec import graph
from forklift_nav.tools.sros2_keystore import domain_id, enforce_environment, verify_keystore
from forklift_nav.tools.sros2_policy import enclave_path, RVIZ

FLAGS = {'true': True, '1': True, 'false': False, '0': False}   # as launch's conditions read them


def flag(name: str, text: str) -> bool:
    """A true/false launch argument (true, false, 1 or 0), or ValueError naming it."""
    try:
        return FLAGS[text.strip().lower()]
    except KeyError:
        raise ValueError(f'launch argument {name} must be true or false, not {text!r}') from None


def security_environment(security: bool, keystore: str, use_sim_time: bool,
                         enclaves: list[str]) -> dict[str, str]:
    """The ROS_SECURITY_* variables of a secured launch ({} without security), else ValueError."""
    if not security:
        return {}
    if use_sim_time:
        raise ValueError('security:=true runs on the wall clock, not with use_sim_time:=true')
    if not keystore:
        raise ValueError('security:=true needs keystore:=DIR (or ROS_SECURITY_KEYSTORE)')
    problems = verify_keystore(Path(keystore), enclaves, domain_id())
    if problems:
        raise ValueError(f'keystore {keystore}: {"; ".join(problems)}')
    return enforce_environment(keystore)


def generate_launch_description():
    """The launch description of the forklift graph, with the simulator unless sim:=false."""
    from ament_index_python.packages import get_package_share_directory
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
    from launch.conditions import IfCondition
    from launch.substitutions import EnvironmentVariable, LaunchConfiguration
    from launch_ros.actions import Node

    from launch import LaunchDescription

    share = get_package_share_directory('forklift_nav')

    def nodes(context):
        def value(name):
            return LaunchConfiguration(name).perform(context)

        namespace = value('namespace')
        ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
        use_sim_time = flag('use_sim_time', value('use_sim_time'))
        specs = graph(flag('sim', value('sim')), namespace, {'use_sim_time': use_sim_time})
        rviz = flag('rviz', value('rviz'))
        names = [spec.executable for spec in specs] + ([RVIZ] if rviz else [])
        environment = security_environment(flag('security', value('security')),
                                           value('keystore'), use_sim_time,
                                           [enclave_path(ns, name) for name in names])
        actions = [SetEnvironmentVariable(k, v) for k, v in environment.items()]
        # namespace= always (also ''): see the module docstring for why.
        actions += [Node(package='forklift_nav', executable=spec.executable,
                         name=spec.executable, namespace=namespace, output='screen',
                         parameters=[value('params_file'), spec.overrides],
                         ros_arguments=['--enclave', enclave_path(ns, spec.executable)])
                    for spec in specs]
        if rviz:     # names relative to the namespace in its config: it sees this truck
            actions.append(Node(package='rviz2', executable='rviz2', namespace=namespace,
                                output='screen', ros_arguments=['--enclave',
                                                                enclave_path(ns, RVIZ)],
                                arguments=['-d', os.path.join(share, 'rviz',
                                                              'forklift_nav.rviz')]))
        return actions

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
        DeclareLaunchArgument('security', default_value='false',
                              description='run under SROS2 (Enforce) with the keystore'),
        DeclareLaunchArgument('keystore',
                              default_value=EnvironmentVariable('ROS_SECURITY_KEYSTORE',
                                                                default_value=''),
                              description='an sros2_keystore keystore, for security:=true'),
        OpaqueFunction(function=nodes),
    ])
