<?xml version="1.0"?>
<package format="3">
  <name>ccr_dynamixel_driver</name>
  <version>0.1.0</version>
  <description>Dynamixel AX-12A (Protocol 1.0) tendon-servo driver of the CCR and a bus emulator on a pseudo-terminal for tests.</description>
  <maintainer email="ccr@example.com">CCR team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ccr_common</exec_depend>
  <exec_depend>ccr_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>dynamixel_sdk</exec_depend>
  <!-- the SDK's PortHandler opens the port with pyserial -->
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
