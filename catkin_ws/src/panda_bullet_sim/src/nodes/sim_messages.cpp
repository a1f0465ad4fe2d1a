#include "sim_messages.h"

#include <stdexcept>
#include <vector>

#include <ros/ros.h>
#include <sensor_msgs/image_encodings.h>

#include "rope_common/node_params.h"

namespace panda_bullet_sim {

using panda_model::kJointNames;

Eigen::Vector3d vectorParam(ros::NodeHandle& nh, const std::string& name,
                            const Eigen::Vector3d& fallback) {
  const std::vector<double> v = rope_common::loggedParam(
      nh, name, std::vector<double>{fallback.x(), fallback.y(), fallback.z()},
      {[](const std::vector<double>& x) { return x.size() == 3; }, "3 numbers (x, y, z)"});
  return {v[0], v[1], v[2]};
}

geometry_msgs::TransformStamped toTransform(const Eigen::Isometry3d& pose,
                                            const std::string& parent, const std::string& child,
                                            const ros::Time& stamp) {
  geometry_msgs::TransformStamped t;
  t.header.stamp = stamp;
  t.header.frame_id = parent;
  t.child_frame_id = child;
  t.transform.translation.x = pose.translation().x();
  t.transform.translation.y = pose.translation().y();
  t.transform.translation.z = pose.translation().z();
  const Eigen::Quaterniond q(pose.linear());
  t.transform.rotation.x = q.x();
  t.transform.rotation.y = q.y();
  t.transform.rotation.z = q.z();
  t.transform.rotation.w = q.w();
  return t;
}

sensor_msgs::Image toImage(const cv::Mat& rgb, const ros::Time& stamp, const std::string& frame) {
  sensor_msgs::Image image;
  image.header.stamp = stamp;
  image.header.frame_id = frame;
  image.height = static_cast<std::uint32_t>(rgb.rows);
  image.width = static_cast<std::uint32_t>(rgb.cols);
  image.encoding = sensor_msgs::image_encodings::RGB8;
  image.step = static_cast<std::uint32_t>(rgb.cols * 3);
  image.data.assign(rgb.data, rgb.data + rgb.total() * 3);
  return image;
}

sensor_msgs::CameraInfo toCameraInfo(const PerspectiveCamera& camera, const ros::Time& stamp) {
  sensor_msgs::CameraInfo info;
  info.header.stamp = stamp;
  info.header.frame_id = "camera_optical";
  info.width = static_cast<std::uint32_t>(camera.width);
  info.height = static_cast<std::uint32_t>(camera.height);
  info.distortion_model = "plumb_bob";
  info.D = {0, 0, 0, 0, 0};
  info.K = {camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1};
  info.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  info.P = {camera.fx, 0, camera.cx, 0, 0, camera.fy, camera.cy, 0, 0, 0, 1, 0};
  return info;
}

sensor_msgs::JointState toJointState(const JointVector& q, const ros::Time& stamp) {
  sensor_msgs::JointState joints;
  joints.header.stamp = stamp;
  for (int j = 0; j < kPandaJoints; ++j) {
    joints.name.push_back(kJointNames[j]);
    joints.position.push_back(q[j]);
  }
  return joints;
}

panda_model::JointTrajectory trajectoryFromMsg(const trajectory_msgs::JointTrajectory& msg) {
  std::vector<int> index(kPandaJoints, -1);
  for (std::size_t i = 0; i < msg.joint_names.size(); ++i)
    for (int j = 0; j < kPandaJoints; ++j)
      if (msg.joint_names[i] == kJointNames[j]) index[j] = static_cast<int>(i);
  for (int j = 0; j < kPandaJoints; ++j) {
    if (index[j] < 0 || msg.joint_names.size() != kPandaJoints)
      throw std::invalid_argument("joint_names must be panda_joint1..7 (got " +
                                  std::to_string(msg.joint_names.size()) + " names, " +
                                  kJointNames[j] + (index[j] < 0 ? " missing)" : ")"));
  }
  std::vector<panda_model::TrajectoryPoint> points;
  for (std::size_t p = 0; p < msg.points.size(); ++p) {
    const auto& in = msg.points[p];
    if (in.positions.size() != kPandaJoints)
      throw std::invalid_argument("point " + std::to_string(p) + " has " +
                                  std::to_string(in.positions.size()) + " positions, expected 7");
    panda_model::TrajectoryPoint point;
    for (int j = 0; j < kPandaJoints; ++j) point.positions[j] = in.positions[index[j]];
    if (in.velocities.size() == kPandaJoints)
      for (int j = 0; j < kPandaJoints; ++j) point.velocities.push_back(in.velocities[index[j]]);
    else if (!in.velocities.empty())
      throw std::invalid_argument("point " + std::to_string(p) + " has " +
                                  std::to_string(in.velocities.size()) +
                                  " velocities, expected 0 or 7");
    point.time_from_start_s = in.time_from_start.toSec();
    points.push_back(point);
  }
  return panda_model::JointTrajectory(points);
}

rope_msgs::FollowTrajectoryResult trajectoryResult(int code, const std::string& message) {
  rope_msgs::FollowTrajectoryResult result;
  result.error_code = code;
  result.message = message;
  return result;
}

}  // namespace panda_bullet_sim
