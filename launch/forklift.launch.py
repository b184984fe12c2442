"""Launch the forklift graph where launch_ros exists (a full ROS 2 Jazzy install).

    ros2 launch forklift_nav forklift.launch.py                    # simulated truck
    ros2 launch forklift_nav forklift.launch.py sim:=false params_file:=/etc/forklift.yaml

The same graph as the `bringup` command: plant simulator (unless sim:=false), NAV200 driver,
PLC bridge and configuration controller, all with one params file. With the simulator the
driver and the bridge open its ptys; without it, the ports of the params file. The simulated
graph stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless set), so that a demo
never reaches a real truck on the same network.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

SIM_PORTS = {'nav200_driver': '/tmp/forklift_nav/default/nav200',
             'plc_bridge': '/tmp/forklift_nav/default/plc'}


def generate_launch_description():
    """The launch description of the forklift graph, with the simulator unless sim:=false."""
    params = LaunchConfiguration('params_file')
    sim = LaunchConfiguration('sim')

    def node(executable, overrides=None, condition=None):
        return Node(package='forklift_nav', executable=executable, name=executable,
                    output='screen', parameters=[params] + ([overrides] if overrides else []),
                    condition=condition)

    simulated = [
        node('plant_simulator', {'nav200_link': SIM_PORTS['nav200_driver'],
                                 'plc_link': SIM_PORTS['plc_bridge']}, IfCondition(sim)),
        node('nav200_driver', {'port': SIM_PORTS['nav200_driver']}, IfCondition(sim)),
        node('plc_bridge', {'port': SIM_PORTS['plc_bridge']}, IfCondition(sim)),
    ]
    real = [node('nav200_driver', condition=UnlessCondition(sim)),
            node('plc_bridge', condition=UnlessCondition(sim))]
    default_params = os.path.join(get_package_share_directory('forklift_nav'), 'config',
                                  'forklift_nav.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameters of every node'),
        DeclareLaunchArgument('sim', default_value='true',
                              description='run the plant simulator and use its ports'),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE',
                               EnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                                   default_value='LOCALHOST'),
                               condition=IfCondition(sim)),
        *simulated, *real,
        node('configuration_controller'),
    ])
