<?xml version="1.0"?>
<package format="3">
  <name>rope_stack_tests</name>
  <version>0.1.0</version>
  <description>
    Cross-package tests of the rope stack: pytest suites that hold two packages against each
    other (the C++ and torch image losses, the refiner tools) and the repository's own tooling.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <test_depend>rospy</test_depend>
  <test_depend>rosbag</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>rope_msgs</test_depend>
  <test_depend>rope_common</test_depend>
  <test_depend>rope_estimator_cpp</test_depend>
  <test_depend>rope_learning_py</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
