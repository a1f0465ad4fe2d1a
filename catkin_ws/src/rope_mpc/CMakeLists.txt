cmake_minimum_required(VERSION 3.16)
project(rope_mpc)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Ruckig's headers need C++20.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

set(CATKIN_COMPONENTS roscpp actionlib rope_msgs rope_common trajectory_msgs)
find_package(catkin REQUIRED COMPONENTS ${CATKIN_COMPONENTS})
find_package(Eigen3 REQUIRED)
# Built by scripts/setup into .deps/ruckig-<version> and passed in as ruckig_DIR.
find_package(ruckig 0.19.4 EXACT REQUIRED)
message(STATUS "rope_mpc: Ruckig ${ruckig_VERSION} from ${ruckig_DIR}")

catkin_package(CATKIN_DEPENDS ${CATKIN_COMPONENTS})

# Not written yet: the MPPI planner, the Ruckig executor and mppi_node
# (see README.md).
