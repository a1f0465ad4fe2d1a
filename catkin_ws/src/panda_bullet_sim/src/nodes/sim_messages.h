// sim_node's conversions between ROS messages and the simulator's types: parameters, tf, images,
// camera info, joint states and the follow_trajectory goal and result. ROS side only.
#pragma once

#include <string>

#include <geometry_msgs/TransformStamped.h>
#include <ros/node_handle.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/JointState.h>
#include <trajectory_msgs/JointTrajectory.h>
#include <opencv2/core.hpp>

#include "panda_bullet_sim/camera_renderer.h"
#include "panda_model/joint_trajectory.h"
#include "rope_msgs/FollowTrajectoryAction.h"

namespace panda_bullet_sim {

/// `~name` as three numbers, or `fallback` when unset (logged either way); throws
/// rope_common::ParamError naming the parameter when it is not a list of three numbers.
Eigen::Vector3d vectorParam(ros::NodeHandle& nh, const std::string& name,
                            const Eigen::Vector3d& fallback);

geometry_msgs::TransformStamped toTransform(const Eigen::Isometry3d& pose,
                                            const std::string& parent, const std::string& child,
                                            const ros::Time& stamp);

/// An rgb8 image message of an 8-bit, 3-channel RGB image.
sensor_msgs::Image toImage(const cv::Mat& rgb, const ros::Time& stamp, const std::string& frame);

/// The perspective camera's intrinsics (no distortion), frame `camera_optical`.
sensor_msgs::CameraInfo toCameraInfo(const PerspectiveCamera& camera, const ros::Time& stamp);

/// panda_joint1..7 at `q` (radians).
sensor_msgs::JointState toJointState(const JointVector& q, const ros::Time& stamp);

/// The trajectory of a follow_trajectory goal, its joints mapped onto panda_joint1..7 whatever
/// their order. Throws std::invalid_argument with the reason for missing joint names or points of
/// the wrong length.
panda_model::JointTrajectory trajectoryFromMsg(const trajectory_msgs::JointTrajectory& msg);

rope_msgs::FollowTrajectoryResult trajectoryResult(int code, const std::string& message);

}  // namespace panda_bullet_sim
