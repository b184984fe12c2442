"""Parameters without ROS: reading ROS 2 params files as rcl does."""
