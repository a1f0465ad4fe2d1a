<?xml version="1.0"?>
<package format="3">
  <name>panda_bullet_sim</name>
  <version>0.1.0</version>
  <description>
    Bullet soft-body rope on a table, a kinematic Franka Panda with gripper, camera renderer,
    dataset generator and the simulator node.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>roscpp</depend>
  <depend>actionlib</depend>
  <depend>rope_msgs</depend>
  <depend>std_srvs</depend>
  <depend>rope_common</depend>
  <depend>sensor_msgs</depend>
  <depend>tf2_ros</depend>
  <depend>rosgraph_msgs</depend>
  <depend>roslib</depend>
  <depend>visualization_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>panda_model</depend>
  <depend>bullet</depend>
  <depend>eigen</depend>
  <depend>libopencv-dev</depend>
  <depend>hdf5</depend>
  <depend>yaml-cpp</depend>
  <exec_depend>python3-h5py</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>gtest</test_depend>
  <test_depend>rostest</test_depend>
</package>
