// Reading a node's private parameters the way every node of the stack does: the value, or the
// fallback, logged at start-up either way (franka_ros's habit).
#pragma once

#include <string>

#include <ros/ros.h>

namespace rope_common {

/// `~name` from `pnh`, or `fallback` when it is not set; logs "~name = value" (and "(default)").
template <typename T>
T loggedParam(ros::NodeHandle& pnh, const std::string& name, const T& fallback) {
  T value;
  if (pnh.getParam(name, value)) {
    ROS_INFO_STREAM("~" << name << " = " << value);
    return value;
  }
  ROS_INFO_STREAM("~" << name << " = " << fallback << " (default)");
  return fallback;
}

}  // namespace rope_common
