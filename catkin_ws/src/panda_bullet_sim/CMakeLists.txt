cmake_minimum_required(VERSION 3.16)
project(panda_bullet_sim)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

set(CATKIN_COMPONENTS roscpp roslib actionlib rope_msgs std_srvs rope_common sensor_msgs tf2_ros rosgraph_msgs
  visualization_msgs geometry_msgs panda_model)
find_package(catkin REQUIRED COMPONENTS ${CATKIN_COMPONENTS})
find_package(Bullet REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(yaml-cpp REQUIRED)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES ${PROJECT_NAME}
  CATKIN_DEPENDS ${CATKIN_COMPONENTS})

include_directories(include)
include_directories(SYSTEM ${catkin_INCLUDE_DIRS} ${EIGEN3_INCLUDE_DIRS} ${BULLET_INCLUDE_DIRS}
  ${OpenCV_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})

# The ROS-free core: rope world, parameters, renderer, datasets (the arm's kinematics: panda_model).
add_library(${PROJECT_NAME}
  src/camera_renderer.cpp
  src/dataset_generator.cpp
  src/motion_replay.cpp
  src/rope_params.cpp
  src/rope_mechanics.cpp
  src/rope_world.cpp
  src/rope_world_gripper.cpp)
# The ROS-free library links the ROS-free cores it uses, not ${catkin_LIBRARIES} (roscpp).
set(CORE_LIBRARIES ${catkin_LIBRARIES})
list(FILTER CORE_LIBRARIES INCLUDE REGEX "(rope_common_core|panda_model)")
target_link_libraries(${PROJECT_NAME} ${CORE_LIBRARIES} ${BULLET_LIBRARIES} ${OpenCV_LIBS}
  ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES} yaml-cpp)
add_dependencies(${PROJECT_NAME} ${catkin_EXPORTED_TARGETS})

foreach(tool bench_sim contact_sheet generate_dataset replay_motion rope_state_for_seed)
  add_executable(${tool} src/tools/${tool}.cpp)
  # roslib: the tools find config/rope.yaml through ros::package
  target_link_libraries(${tool} ${PROJECT_NAME} ${catkin_LIBRARIES})
endforeach()
add_executable(sim_node src/nodes/sim_node.cpp src/nodes/sim_messages.cpp)
target_link_libraries(sim_node ${PROJECT_NAME} ${catkin_LIBRARIES})
add_dependencies(sim_node ${catkin_EXPORTED_TARGETS})

install(TARGETS ${PROJECT_NAME} bench_sim contact_sheet generate_dataset replay_motion
  rope_state_for_seed sim_node
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY config DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
catkin_install_python(PROGRAMS scripts/rope_shape_report
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/sim_node.test DEPENDENCIES sim_node)
  add_rostest(test/sim_node_stretch.test DEPENDENCIES sim_node)
  foreach(name rope_params dataset_generator camera_renderer rope_world rope_mechanics rope_physics
      motion_replay)
    catkin_add_gtest(test_${name} test/test_${name}.cpp)
    target_link_libraries(test_${name} ${PROJECT_NAME} gtest_main)
  endforeach()
endif()
