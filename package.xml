<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>forklift_nav</name>
  <version>0.1.0</version>
  <description>
    Robust configuration (position and heading) control of an autonomous forklift with one rear
    steered-and-driven wheel: SICK NAV200 driver, configuration controller, PLC bridge over RS-232
    and a plant simulator.
  </description>
  <maintainer email="forklift-nav@example.com">forklift_nav maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags (bag_record, bag_play, python -m forklift_nav.replay) is left out on purpose: the
       nodes run without it, and the rosdep key python3-rosbags-pip would make rosdep run pip on
       the system Python, which Ubuntu Noble refuses (PEP 668, externally managed). On the truck
       it is a pip install for the user that runs the bag tools (README, "Install"); the bag
       tools say so in one line when it is missing. -->
  <exec_depend>python3-cryptography</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
