<?xml version="1.0"?>
<package format="3">
  <name>ccr_model</name>
  <version>0.1.0</version>
  <description>Closed-chain Cosserat (GVS) model of the co-manipulative continuum robot: kinematics, statics, dynamics, regressor, projector, tendon maps and a plant integrator. Pure numpy/scipy, no ROS dependency.</description>
  <maintainer email="ccr@example.com">CCR team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
