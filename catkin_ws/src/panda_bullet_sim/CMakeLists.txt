cmake_minimum_required(VERSION 3.16)
project(panda_bullet_sim)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

set(CATKIN_COMPONENTS roscpp actionlib rope_msgs rope_common sensor_msgs tf2_ros rosgraph_msgs)
find_package(catkin REQUIRED COMPONENTS ${CATKIN_COMPONENTS})
find_package(Bullet REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(yaml-cpp REQUIRED)

catkin_package(CATKIN_DEPENDS ${CATKIN_COMPONENTS})

# Not written yet: the rope world, Panda kinematics, camera renderer, dataset generator and
# sim_node (see README.md).
