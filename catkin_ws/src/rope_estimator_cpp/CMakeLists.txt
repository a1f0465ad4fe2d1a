cmake_minimum_required(VERSION 3.16)
project(rope_estimator_cpp)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

set(CATKIN_COMPONENTS roscpp rope_msgs rope_common sensor_msgs cv_bridge message_filters tf2_ros)
find_package(catkin REQUIRED COMPONENTS ${CATKIN_COMPONENTS})
find_package(Eigen3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)

catkin_package(CATKIN_DEPENDS ${CATKIN_COMPONENTS})

# Not written yet: the image loss, the refiner, rectification and their nodes
# (see README.md).
