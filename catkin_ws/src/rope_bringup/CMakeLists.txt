cmake_minimum_required(VERSION 3.16)
project(rope_bringup)

find_package(catkin REQUIRED)

catkin_python_setup()

catkin_package()

# The shell start-up scripts run from the source folder (rosrun finds them there); the Python
# modules in src/rope_bringup are run with `python -m`.
install(DIRECTORY config DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
install(PROGRAMS scripts/start_stack scripts/set_goal scripts/run_trial scripts/analyze_trials
  scripts/demo scripts/experiment_manipulation scripts/bench_planning scripts/soak
  scripts/finetune_ablation
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
catkin_install_python(PROGRAMS scripts/bench_refine scripts/results_tables DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/closed_loop.test)
  add_rostest(test/failed_actions.test)
  add_rostest(test/process_faults.test)
endif()
