cmake_minimum_required(VERSION 3.16)
project(rope_learning_py)

find_package(catkin REQUIRED COMPONENTS rospy rope_msgs rope_common sensor_msgs cv_bridge)

catkin_python_setup()

catkin_package(CATKIN_DEPENDS rospy rope_msgs rope_common sensor_msgs cv_bridge)

# The importable rope_learning library (src/rope_learning); its tests are pytest suites in test/
# that scripts/test runs.

catkin_install_python(
  PROGRAMS nodes/dynamics_server scripts/train_dynamics scripts/eval_dynamics scripts/bench_dynamics
    scripts/dynamics_data_efficiency nodes/perception_node scripts/train_perception
    scripts/eval_perception scripts/estimate_image scripts/bench_perception
    scripts/export_checkpoint scripts/finetune_perception scripts/eval_finetune scripts/eval_factors
    scripts/eval_photo_perception scripts/eval_tracking scripts/bench_image_loss
    scripts/identify_sim_params
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/dynamics_server.test)
  add_rostest(test/perception_node.test)
endif()
