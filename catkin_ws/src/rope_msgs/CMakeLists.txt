cmake_minimum_required(VERSION 3.16)
project(rope_msgs)

find_package(catkin REQUIRED COMPONENTS
  message_generation actionlib_msgs std_msgs geometry_msgs trajectory_msgs)

add_message_files(FILES RopeState.msg RopeAction.msg ActionPlan.msg PlannerStatus.msg
  ExecutedAction.msg)
add_service_files(FILES Rollout.srv ResetRope.srv Grasp.srv Release.srv)
add_action_files(FILES FollowTrajectory.action)

generate_messages(DEPENDENCIES actionlib_msgs std_msgs geometry_msgs trajectory_msgs)

catkin_package(CATKIN_DEPENDS
  message_runtime actionlib_msgs std_msgs geometry_msgs trajectory_msgs)
