<?xml version="1.0"?>
<package format="3">
  <name>rope_stack_tests</name>
  <version>0.1.0</version>
  <description>
    Cross-package tests of the rope stack: rostest launch files with their test nodes, and
    pytest suites. Linked into catkin_ws/src so that `catkin_make run_tests` runs the rostests.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <test_depend>rostest</test_depend>
  <test_depend>rospy</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>visualization_msgs</test_depend>
  <test_depend>rope_msgs</test_depend>
  <test_depend>rope_common</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
