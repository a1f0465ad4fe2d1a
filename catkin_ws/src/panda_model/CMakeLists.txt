cmake_minimum_required(VERSION 3.16)
project(panda_model)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

find_package(catkin REQUIRED)
find_package(Eigen3 REQUIRED)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES ${PROJECT_NAME}
  DEPENDS EIGEN3)

include_directories(include)
include_directories(SYSTEM ${EIGEN3_INCLUDE_DIRS})

# ROS-free: the Panda's kinematics, joint limits and the checks a joint trajectory passes, shared
# by the simulator (which executes trajectories) and the executor (which makes them).
add_library(${PROJECT_NAME}
  src/joint_trajectory.cpp
  src/panda_kinematics.cpp)

install(TARGETS ${PROJECT_NAME}
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  foreach(name panda_kinematics joint_trajectory)
    catkin_add_gtest(test_${name} test/test_${name}.cpp)
    target_link_libraries(test_${name} ${PROJECT_NAME} gtest_main)
  endforeach()
endif()
