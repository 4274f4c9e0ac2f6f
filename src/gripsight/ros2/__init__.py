"""gripsight in a ROS 2 graph: the ``gripsight ros2`` node and its message conversions.

:mod:`gripsight.ros2.messages` turns events into ``std_msgs`` messages and ROS images
into frames without importing rclpy; :mod:`gripsight.ros2.node` is the node itself and
needs a ROS 2 installation (``source /opt/ros/<distro>/setup.bash``). See ``docs/ros2.md``.
"""
