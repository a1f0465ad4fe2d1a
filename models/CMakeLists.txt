cmake_minimum_required(VERSION 3.16)
project(rope_models)

find_package(catkin REQUIRED)
catkin_package()

install(DIRECTORY ./ DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}
  FILES_MATCHING PATTERN "*.pt" PATTERN "*.json" PATTERN "*.md" PATTERN "*.png")
