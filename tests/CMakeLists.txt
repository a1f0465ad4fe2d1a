cmake_minimum_required(VERSION 3.16)
project(rope_stack_tests)

# Cross-package pytest suites only (scripts/test runs them); the node-level rostests live in the
# package whose nodes they start (rope_bringup for the whole stack).
find_package(catkin REQUIRED)
catkin_package()
