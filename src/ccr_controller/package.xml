<?xml version="1.0"?>
<package format="3">
  <name>ccr_controller</name>
  <version>0.1.0</version>
  <description>Projected adaptive, nominal and baseline midpoint controllers of the CCR, the controller node, and the offline plant-plus-controller harness.</description>
  <maintainer email="ccr@example.com">CCR team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ccr_common</exec_depend>
  <exec_depend>ccr_msgs</exec_depend>
  <exec_depend>ccr_model</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
