cmake_minimum_required(VERSION 3.16)
project(rope_estimator_cpp)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra)

set(CATKIN_COMPONENTS roscpp rope_msgs rope_common sensor_msgs cv_bridge message_filters tf2_ros
  visualization_msgs)
find_package(catkin REQUIRED COMPONENTS ${CATKIN_COMPONENTS})
find_package(Eigen3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES ${PROJECT_NAME}
  CATKIN_DEPENDS ${CATKIN_COMPONENTS})

include_directories(include)
include_directories(SYSTEM ${catkin_INCLUDE_DIRS} ${EIGEN3_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})

# The ROS-free core: renderer, colour model, image loss, regulariser, refiner.
add_library(${PROJECT_NAME}
  src/chain_regularizer.cpp
  src/color_model.cpp
  src/image_loss.cpp
  src/loss_cases.cpp
  src/rope_refiner.cpp
  src/rope_renderer.cpp
  src/scaled_refiner.cpp
  src/topdown_rectifier.cpp
  src/vector_math.cpp)
# The ROS-free library links the ROS-free cores it uses, not ${catkin_LIBRARIES} (roscpp).
set(CORE_LIBRARIES ${catkin_LIBRARIES})
list(FILTER CORE_LIBRARIES INCLUDE REGEX "(rope_common_core|panda_model)")
target_link_libraries(${PROJECT_NAME} ${OpenCV_LIBS} ${CORE_LIBRARIES})
# glibc's SIMD maths (libmvec) for the per-pixel exp and log, where there is one (x86-64).
find_library(MVEC_LIBRARY mvec)
if(MVEC_LIBRARY AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  target_link_libraries(${PROJECT_NAME} ${MVEC_LIBRARY})
  set_source_files_properties(src/vector_math.cpp PROPERTIES
    COMPILE_DEFINITIONS ROPE_ESTIMATOR_LIBMVEC COMPILE_OPTIONS "-O3;-fno-math-errno")
endif()
# The renderer's inner loop is written without branches; without trapping maths GCC may compute
# both sides of its selects and vectorise it (results unchanged: no reassociation).
set_source_files_properties(src/rope_renderer.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
add_dependencies(${PROJECT_NAME} ${catkin_EXPORTED_TARGETS})

foreach(tool image_loss_cases refine_image)
  add_executable(${tool} src/tools/${tool}.cpp)
  target_link_libraries(${tool} ${PROJECT_NAME} ${catkin_LIBRARIES})
endforeach()

foreach(node rectify_node refiner_node)
  add_executable(${node} src/nodes/${node}.cpp)
  target_link_libraries(${node} ${PROJECT_NAME} ${catkin_LIBRARIES})
endforeach()

install(TARGETS ${PROJECT_NAME} image_loss_cases refine_image rectify_node refiner_node
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/rectify_node.test DEPENDENCIES rectify_node)
  add_rostest(test/refiner_node.test DEPENDENCIES refiner_node)
  add_rostest(test/refiner_node_tracking.test DEPENDENCIES refiner_node)
  foreach(name rope_renderer color_model image_loss chain_regularizer rope_refiner scaled_refiner
               topdown_rectifier vector_math)
    catkin_add_gtest(test_${name} test/test_${name}.cpp)
    target_link_libraries(test_${name} ${PROJECT_NAME} gtest_main)
  endforeach()
  # The vectors shared with the torch twin (made by rope_learning_py's make_image_loss_vectors).
  catkin_add_gtest(test_loss_cases test/test_loss_cases.cpp)
  target_link_libraries(test_loss_cases ${PROJECT_NAME} gtest_main)
  target_compile_definitions(test_loss_cases PRIVATE
    LOSS_CASES_JSON="${CMAKE_CURRENT_SOURCE_DIR}/../../../tests/data/image_loss_vectors/cases.json")
endif()
