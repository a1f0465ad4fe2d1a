<?xml version="1.0"?>
<package format="3">
  <name>panda_model</name>
  <version>0.1.0</version>
  <description>
    The Franka Panda as the stack models it, ROS-free: forward and top-down inverse kinematics,
    Franka's joint limits, and the checks a joint trajectory passes before it runs.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>eigen</depend>
  <test_depend>gtest</test_depend>
</package>
