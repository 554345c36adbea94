<?xml version="1.0"?>
<package format="3">
  <name>ccr_bringup</name>
  <version>0.1.0</version>
  <description>Launch, recording (MCAP), replay and analysis tools of the CCR stack, and the scenario files that tie the nodes together.</description>
  <maintainer email="ccr@example.com">CCR team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ccr_common</exec_depend>
  <exec_depend>ccr_msgs</exec_depend>
  <exec_depend>ccr_model</exec_depend>
  <exec_depend>ccr_controller</exec_depend>
  <exec_depend>ccr_sim</exec_depend>
  <exec_depend>ccr_vicon_bridge</exec_depend>
  <exec_depend>ccr_dynamixel_driver</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- MCAP bags: mcap-ros2-support is a rosdep key (installed with pip); the readers of
       compressed chunks are not -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
    <!-- pip only (no rosdep key; pinned in requirements.txt): mcap, zstandard, lz4 -->
  </export>
</package>
