cmake_minimum_required(VERSION 3.16)
project(rope_learning_py)

find_package(catkin REQUIRED COMPONENTS rospy rope_msgs rope_common sensor_msgs cv_bridge)

catkin_package(CATKIN_DEPENDS rospy rope_msgs rope_common sensor_msgs cv_bridge)

# Not written yet: the importable rope_learning library (perception, image loss in torch,
# finetuning, dynamics), its CLIs and nodes (see README.md).
