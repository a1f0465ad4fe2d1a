<?xml version="1.0"?>
<package format="3">
  <name>rope_mpc</name>
  <version>0.1.0</version>
  <description>
    MPPI planner over learned rope dynamics and an executor that turns plans into Ruckig-smoothed,
    jerk-limited Panda joint trajectories.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>roscpp</depend>
  <depend>actionlib</depend>
  <depend>rope_msgs</depend>
  <depend>std_srvs</depend>
  <depend>rope_common</depend>
  <depend>trajectory_msgs</depend>
  <depend>panda_model</depend>
  <depend>tf2_ros</depend>
  <depend>sensor_msgs</depend>
  <depend>eigen</depend>
  <!-- Ruckig 0.19.4 (C++) is not in Debian: scripts/setup builds it from its PyPI sources. -->
  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
</package>
