cmake_minimum_required(VERSION 3.16)
project(rope_mpc)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# C++17: ROS 1's generated message headers do not compile as C++20 (std::allocator<void>::rebind
# is gone). Ruckig's headers need C++20, so only cartesian_motion.cpp, which keeps Ruckig behind
# its header, is built as C++20 (the object library below).
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

set(CATKIN_COMPONENTS roscpp actionlib rope_msgs std_srvs rope_common trajectory_msgs panda_model tf2_ros sensor_msgs)
find_package(catkin REQUIRED COMPONENTS ${CATKIN_COMPONENTS})
find_package(Eigen3 REQUIRED)
# Built by scripts/setup into .deps/ruckig-<version> and passed in as ruckig_DIR.
find_package(ruckig 0.19.4 EXACT REQUIRED)
message(STATUS "rope_mpc: Ruckig ${ruckig_VERSION} from ${ruckig_DIR}")

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES ${PROJECT_NAME} ${PROJECT_NAME}_ros
  CATKIN_DEPENDS ${CATKIN_COMPONENTS})

include_directories(include)
include_directories(SYSTEM ${catkin_INCLUDE_DIRS} ${EIGEN3_INCLUDE_DIRS})

# The ROS-free core: candidate sequences, the MPPI planner, Ruckig gripper motions, the executor.
add_library(${PROJECT_NAME}_motion OBJECT src/cartesian_motion.cpp)
set_target_properties(${PROJECT_NAME}_motion PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_STANDARD 20)
target_link_libraries(${PROJECT_NAME}_motion PRIVATE ruckig::ruckig)
add_library(${PROJECT_NAME}
  src/action_executor.cpp
  src/baseline_policies.cpp
  src/candidate_actions.cpp
  src/mppi_planner.cpp
  src/trial_controller.cpp
  $<TARGET_OBJECTS:${PROJECT_NAME}_motion>)
# The ROS-free library links the ROS-free cores it uses, not ${catkin_LIBRARIES} (roscpp).
set(CORE_LIBRARIES ${catkin_LIBRARIES})
list(FILTER CORE_LIBRARIES INCLUDE REGEX "(rope_common_core|panda_model)")
# Linked only: Ruckig's INTERFACE cxx_std_20 must not reach the C++17 code.
target_link_libraries(${PROJECT_NAME} $<LINK_ONLY:ruckig::ruckig> ${CORE_LIBRARIES})
add_dependencies(${PROJECT_NAME} ${catkin_EXPORTED_TARGETS})

# The ROS side: the /dynamics/rollout model, the node, the planning benchmark.
add_library(${PROJECT_NAME}_ros src/service_rollout_model.cpp src/arm_client.cpp)
target_link_libraries(${PROJECT_NAME}_ros ${PROJECT_NAME} ${catkin_LIBRARIES})
add_dependencies(${PROJECT_NAME}_ros ${catkin_EXPORTED_TARGETS})
add_executable(mppi_node src/nodes/mppi_node.cpp)
target_link_libraries(mppi_node ${PROJECT_NAME}_ros)
add_executable(bench_planning src/tools/bench_planning.cpp)
target_link_libraries(bench_planning ${PROJECT_NAME}_ros)
add_executable(reachable_points src/tools/reachable_points.cpp)
target_link_libraries(reachable_points ${PROJECT_NAME})

install(TARGETS ${PROJECT_NAME} ${PROJECT_NAME}_ros mppi_node bench_planning reachable_points
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  foreach(name candidate_actions mppi_planner cartesian_motion action_executor baseline_policies
                trial_controller)
    catkin_add_gtest(test_${name} test/test_${name}.cpp)
    target_link_libraries(test_${name} ${PROJECT_NAME} gtest_main)
  endforeach()
endif()

