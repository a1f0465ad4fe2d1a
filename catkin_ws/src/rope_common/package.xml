<?xml version="1.0"?>
<package format="3">
  <name>rope_common</name>
  <version>0.1.0</version>
  <description>
    The ground every package of the rope stack may use, and that uses none of them: rope geometry,
    the top-down camera model and the deviation metric (ROS-free), conversions between rope_msgs
    and Eigen (C++) / numpy (Python) with the validation every node applies, rviz markers,
    node-parameter helpers, test helpers and the rope_state_relay node.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend condition="$ROS_PYTHON_VERSION == 3">python3-setuptools</buildtool_depend>
  <depend>roscpp</depend>
  <depend>rope_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <build_depend>eigen</build_depend>
  <build_export_depend>eigen</build_export_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>gtest</test_depend>
  <exec_depend>rospkg</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
