#include "rope_mpc/arm_client.h"

#include <algorithm>
#include <sstream>

#include <ros/ros.h>
#include <std_srvs/SetBool.h>

#include "rope_common/service_call.h"
#include "rope_msgs/Grasp.h"
#include "rope_msgs/Release.h"

namespace rope_mpc {

using panda_model::kJointNames;

ArmClient::ArmClient(ros::NodeHandle& nh, double service_timeout_s)
    : nh_(nh),
      service_timeout_s_(service_timeout_s),
      tf_listener_(tf_buffer_),
      trajectory_client_(nh, "panda/follow_trajectory", true),
      joints_sub_(nh.subscribe("joint_states", 5, &ArmClient::onJoints, this)) {}

Eigen::Isometry3d ArmClient::baseInTable() {
  const geometry_msgs::TransformStamped t =
      tf_buffer_.lookupTransform("table", "panda_link0", ros::Time(0), ros::Duration(30.0));
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() << t.transform.translation.x, t.transform.translation.y,
      t.transform.translation.z;
  const auto& r = t.transform.rotation;
  pose.linear() = Eigen::Quaterniond(r.w, r.x, r.y, r.z).toRotationMatrix();
  ROS_INFO_STREAM("panda_link0 in table: (" << pose.translation().transpose() << ") m");
  return pose;
}

std::optional<panda_model::JointVector> ArmClient::joints() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return joints_;
}

void ArmClient::onJoints(const sensor_msgs::JointState& msg) {
  panda_model::JointVector q;
  for (int j = 0; j < panda_model::kPandaJoints; ++j) {
    const auto found = std::find(msg.name.begin(), msg.name.end(), kJointNames[j]);
    if (found == msg.name.end() || msg.position.size() != msg.name.size()) {
      ROS_ERROR_THROTTLE(5.0, "dropped joint_states: %s missing or positions of the wrong length",
                         kJointNames[j]);
      return;
    }
    q[j] = msg.position[static_cast<std::size_t>(found - msg.name.begin())];
  }
  if (!q.allFinite()) return;
  std::lock_guard<std::mutex> lock(mutex_);
  joints_ = q;
}

std::string ArmClient::runTrajectory(const ExecutionStep& s,
                                     const std::function<bool()>& cancelled) {
  // A wall-clock deadline: on sim time, simulated seconds can pass much faster than the
  // connection to the server is made.
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(10.0);
  while (!trajectory_client_.waitForServer(ros::Duration(0.1))) {
    if (ros::WallTime::now() > deadline || !ros::ok()) {
      return "the action server panda/follow_trajectory is not there (10 s)";
    }
  }
  rope_msgs::FollowTrajectoryGoal goal;
  goal.trajectory.joint_names.assign(kJointNames, kJointNames + panda_model::kPandaJoints);
  for (const auto& point : s.trajectory.points()) {
    trajectory_msgs::JointTrajectoryPoint p;
    p.positions.assign(point.positions.data(), point.positions.data() + panda_model::kPandaJoints);
    p.velocities = point.velocities;
    p.time_from_start = ros::Duration(point.time_from_start_s);
    goal.trajectory.points.push_back(p);
  }
  const double bound_s = s.trajectory.duration() + 10.0;
  trajectory_client_.sendGoal(goal);
  // ROS time bounds the motion (the simulator may run slower or faster than the wall clock); a
  // ROS clock that stands still for bound_s of wall time (the simulator stopped) ends it too.
  const ros::Time ros_deadline = ros::Time::now() + ros::Duration(bound_s);
  ros::Time last_tick = ros::Time::now();
  ros::WallTime still_since = ros::WallTime::now();
  while (!trajectory_client_.getState().isDone()) {
    if (!ros::ok()) return "shutting down";
    if (cancelled && cancelled()) {
      trajectory_client_.cancelGoal();  // the arm stops where it is
      return "the trajectory was cancelled";
    }
    const ros::Time now = ros::Time::now();
    if (now != last_tick) last_tick = now, still_since = ros::WallTime::now();
    const bool clock_stopped = (ros::WallTime::now() - still_since).toSec() > bound_s;
    if (now > ros_deadline || clock_stopped) {
      trajectory_client_.cancelGoal();
      std::ostringstream why;
      why << "the trajectory was not executed: no result within " << bound_s << " s "
          << (clock_stopped ? "of wall time, the ROS clock standing still (the simulator stopped?)"
                            : "(its duration + 10 s)");
      return why.str();
    }
    ros::WallDuration(0.005).sleep();
  }
  const actionlib::SimpleClientGoalState done = trajectory_client_.getState();
  if (done != actionlib::SimpleClientGoalState::SUCCEEDED) {
    const auto result = trajectory_client_.getResult();
    std::string why = result && !result->message.empty() ? result->message : done.toString();
    if (result) why += " (error_code " + std::to_string(result->error_code) + ")";
    return "the trajectory was not executed: " + why;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  joints_ = s.trajectory.points().back().positions;
  return "";
}

std::string ArmClient::grasp() {
  rope_msgs::Grasp srv;
  srv.request.width_m = 0.0;
  srv.request.force_n = 20.0;
  const std::string problem =
      rope_common::callService(nh_, "panda/gripper/grasp", srv, service_timeout_s_);
  if (!problem.empty()) return problem;
  return srv.response.success ? "" : srv.response.message;
}

std::string ArmClient::release() {
  rope_msgs::Release srv;
  srv.request.width_m = 0.08;
  const std::string problem =
      rope_common::callService(nh_, "panda/gripper/release", srv, service_timeout_s_);
  if (!problem.empty()) return problem;
  return srv.response.success ? "" : srv.response.message;
}

std::string ArmClient::run(const ExecutionStep& step, const std::function<bool()>& cancelled) {
  if (step.kind == ExecutionStep::Kind::kMove) return runTrajectory(step, cancelled);
  if (step.kind == ExecutionStep::Kind::kGrasp) return grasp();
  return release();
}

SimPause::SimPause(ros::NodeHandle& nh, const std::string& service, double timeout_s)
    : nh_(nh), service_(service), timeout_s_(timeout_s) {
  if (!service_.empty()) paused_ = call(true);
}

void SimPause::lift() const {
  if (paused_) paused_ = !call(false);
}

bool SimPause::call(bool pause) const {
  // A robot without the service: at once, not after a wait on every plan.
  if (!ros::service::exists(nh_.resolveName(service_), false)) {
    ROS_WARN_THROTTLE(60.0, "~pause_sim_while_planning: %s is not there; planning unpaused",
                      nh_.resolveName(service_).c_str());
    return false;
  }
  std_srvs::SetBool srv;
  srv.request.data = pause;
  const std::string problem = rope_common::callService(nh_, service_, srv, timeout_s_);
  if (!problem.empty()) {
    ROS_WARN_THROTTLE(60.0, "~pause_sim_while_planning: %s; planning unpaused", problem.c_str());
    return false;
  }
  if (!srv.response.success) ROS_WARN_STREAM("sim/pause: " << srv.response.message);
  return srv.response.success;
}

}  // namespace rope_mpc
