<?xml version="1.0"?>
<package format="3">
  <name>rope_msgs</name>
  <version>0.1.0</version>
  <description>Messages, services and actions shared by every node of the rope manipulation stack.</description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
  <depend>actionlib_msgs</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>trajectory_msgs</depend>
</package>
