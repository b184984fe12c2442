"""The ROS glue the nodes share: the node main, /diagnostics, QoS conversions.

With `nodes` and `tools`, the only rooms that may import rclpy or a message package.
"""
