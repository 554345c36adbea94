<?xml version="1.0"?>
<package format="3">
  <name>ccr_vicon_bridge</name>
  <version>0.1.0</version>
  <description>Motion-capture bridge of the CCR: marker sources (Vicon DataStream or replay) and the node that turns markers into base frame, tip poses and the rod midpoint.</description>
  <maintainer email="ccr@example.com">CCR team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ccr_common</exec_depend>
  <exec_depend>ccr_msgs</exec_depend>
  <exec_depend>ccr_model</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
    <!-- pip only (no rosdep key; pinned in requirements.txt): motioncapture -->
    <!-- pip only, optional (no rosdep key, not in requirements.txt; only the datastream
         source backend imports it): pyvicon-datastream -->
  </export>
</package>
