cmake_minimum_required(VERSION 3.16)
project(rope_common)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

find_package(catkin REQUIRED COMPONENTS roscpp rope_msgs geometry_msgs visualization_msgs)
find_package(Eigen3 REQUIRED)

catkin_python_setup()

# Two libraries: rope_common_core is ROS-free (Eigen only: rope geometry, the top-down camera
# model) and is what the packages' ROS-free libraries link; rope_common_ros holds the message
# conversions and markers, for nodes.
catkin_package(
  INCLUDE_DIRS include
  LIBRARIES ${PROJECT_NAME}_core ${PROJECT_NAME}_ros
  CATKIN_DEPENDS roscpp rope_msgs geometry_msgs visualization_msgs
  DEPENDS EIGEN3)

include_directories(include ${catkin_INCLUDE_DIRS} ${EIGEN3_INCLUDE_DIRS})

add_library(${PROJECT_NAME}_core src/rope_geometry.cpp src/topdown_camera.cpp)
target_include_directories(${PROJECT_NAME}_core PRIVATE ${EIGEN3_INCLUDE_DIRS})

add_library(${PROJECT_NAME}_ros src/rope_markers.cpp src/rope_msgs_conversions.cpp)
add_dependencies(${PROJECT_NAME}_ros ${catkin_EXPORTED_TARGETS})
target_link_libraries(${PROJECT_NAME}_ros ${PROJECT_NAME}_core ${catkin_LIBRARIES})

catkin_install_python(PROGRAMS nodes/rope_state_relay
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS ${PROJECT_NAME}_core ${PROJECT_NAME}_ros
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  foreach(name rope_geometry topdown_camera)
    catkin_add_gtest(test_${name} test/test_${name}.cpp)
    target_link_libraries(test_${name} ${PROJECT_NAME}_core gtest_main)
  endforeach()
  foreach(name rope_msgs_conversions rope_markers)
    catkin_add_gtest(test_${name} test/test_${name}.cpp)
    target_link_libraries(test_${name} ${PROJECT_NAME}_ros gtest_main)
  endforeach()
  find_package(rostest REQUIRED)
  add_rostest(test/rope_state_relay.test)
endif()
