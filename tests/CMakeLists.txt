cmake_minimum_required(VERSION 3.16)
project(rope_stack_tests)

find_package(catkin REQUIRED)
catkin_package()

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  file(GLOB ROSTEST_FILES RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} rostest/*.test)
  foreach(test_file ${ROSTEST_FILES})
    add_rostest(${test_file})
  endforeach()
endif()
