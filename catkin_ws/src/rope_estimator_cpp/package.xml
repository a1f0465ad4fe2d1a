<?xml version="1.0"?>
<package format="3">
  <name>rope_estimator_cpp</name>
  <version>0.1.0</version>
  <description>
    Image rectification, the self-supervised image loss (differentiable rope renderer and
    two-Gaussian EM in RGB) and real-time rope state refinement.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>roscpp</depend>
  <depend>rope_msgs</depend>
  <depend>rope_common</depend>
  <depend>sensor_msgs</depend>
  <depend>cv_bridge</depend>
  <depend>message_filters</depend>
  <depend>tf2_ros</depend>
  <depend>visualization_msgs</depend>
  <depend>eigen</depend>
  <depend>libopencv-dev</depend>
  <depend>nlohmann-json3-dev</depend>
  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
  <exec_depend>panda_bullet_sim</exec_depend>  <!-- eval_refine renders its test images with generate_dataset -->
</package>
