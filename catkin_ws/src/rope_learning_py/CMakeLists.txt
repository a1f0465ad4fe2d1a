cmake_minimum_required(VERSION 3.16)
project(rope_learning_py)

find_package(catkin REQUIRED COMPONENTS rospy rope_msgs rope_common sensor_msgs cv_bridge)

catkin_python_setup()

catkin_package(CATKIN_DEPENDS rospy rope_msgs rope_common sensor_msgs cv_bridge)

# The importable rope_learning library (src/rope_learning); its tests are pytest suites in test/
# that scripts/test runs.
