<?xml version="1.0"?>
<package format="3">
  <name>rope_bringup</name>
  <version>0.1.0</version>
  <description>
    The top floor of the rope stack: composes it (config/stack.yaml and the rosrun start-up
    helpers), sets goals, runs and analyses recorded trials, and holds the manipulation
    experiment, the demo and the training pipelines. It may depend on every package; none
    depends on it.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend condition="$ROS_PYTHON_VERSION == 3">python3-setuptools</buildtool_depend>
  <!-- Every package the stack starts or the tools run. -->
  <exec_depend>rope_msgs</exec_depend>
  <exec_depend>rope_common</exec_depend>
  <exec_depend>rope_models</exec_depend>
  <exec_depend>panda_bullet_sim</exec_depend>
  <exec_depend>rope_estimator_cpp</exec_depend>
  <exec_depend>rope_learning_py</exec_depend>
  <exec_depend>rope_mpc</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>rosgraph</exec_depend>
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rosparam</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>cv_bridge</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>tf2_ros</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
