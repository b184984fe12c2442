"""ament_python build of forklift_nav (colcon) and pip install of the same tree."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'forklift_nav'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
        (os.path.join('share', package_name, 'config', 'drills'), glob('config/drills/*.yaml')),
        (os.path.join('share', package_name, 'config', 'fastdds'), glob('config/fastdds/*.xml')),
        (os.path.join('share', package_name, 'launch'), glob('launch/*.launch.py')),
        (os.path.join('share', package_name, 'rviz'), glob('rviz/*.rviz')),
    ],
    # ROS itself (rclpy, messages) comes from apt on the truck and from requirements.txt in a
    # venv; it is never a pip requirement of the package.
    install_requires=['setuptools', 'cryptography'],
    zip_safe=False,
    maintainer='forklift_nav maintainers',
    maintainer_email='forklift-nav@example.com',
    description='Robust configuration control of an autonomous forklift (ROS 2 Jazzy).',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'nav200_driver = forklift_nav.nodes.nav200_driver:main',
            'plc_bridge = forklift_nav.nodes.plc_bridge:main',
            'configuration_controller = forklift_nav.nodes.configuration_controller:main',
            'send_goal = forklift_nav.tools.send_goal:main',
            'operator_call = forklift_nav.tools.operator_call:main',
            'plant_simulator = forklift_nav.nodes.plant_simulator:main',
            'bringup = forklift_nav.tools.bringup:main',
            'bag_record = forklift_nav.nodes.bag_tools:bag_record',
            'bag_play = forklift_nav.nodes.bag_tools:bag_play',
            'sros2_keystore = forklift_nav.tools.sros2_keystore:main',
            'forklift_visualizer = forklift_nav.nodes.forklift_visualizer:main',
        ],
    },
)
