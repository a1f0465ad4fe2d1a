// The arm, the gripper and the simulator's pause as mppi_node reaches them on ROS: the
// panda/follow_trajectory action, the panda/gripper/{grasp,release} services, joint_states and
// sim/pause. The same topics and services are the real Panda's.
#pragma once

#include <functional>
#include <mutex>
#include <optional>
#include <string>

#include <actionlib/client/simple_action_client.h>
#include <ros/node_handle.h>
#include <sensor_msgs/JointState.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include "panda_model/panda_kinematics.h"
#include "rope_mpc/action_executor.h"
#include "rope_msgs/FollowTrajectoryAction.h"

namespace rope_mpc {

/// Each command returns "" when it was carried out, else what went wrong (for /mppi/status).
/// Every wait is bounded in wall time (a stopped simulator stops the ROS clock with it).
/// Thread-safe: joint_states arrive on a spinner thread.
class ArmClient {
 public:
  /// @param service_timeout_s the bound on each gripper service call (wall seconds)
  explicit ArmClient(ros::NodeHandle& nh, double service_timeout_s = 10.0);
  void setServiceTimeout(double seconds) { service_timeout_s_ = seconds; }

  /// panda_link0 in `table` from tf (the simulator publishes it; a calibration on the robot),
  /// waiting up to 30 s for it. Throws tf2::TransformException when it does not come.
  Eigen::Isometry3d baseInTable();

  /// The last valid joint_states (radians), none before the first.
  std::optional<panda_model::JointVector> joints() const;

  /// Sends a move step to panda/follow_trajectory and waits for it: the server within 10 s of
  /// wall time, the result within the motion's duration + 10 s of ROS time, and, while the ROS
  /// clock stands still (a stopped simulator), within that bound in wall time; a goal that runs
  /// out is cancelled, and so is one for which `cancelled` (polled while it runs) turns true.
  /// On success the joints are its end.
  std::string runTrajectory(const ExecutionStep& step, const std::function<bool()>& cancelled = {});
  std::string grasp();
  std::string release();
  /// Runs one step of an ExecutionPlan with the arm (a move, `cancelled` as runTrajectory) or the
  /// gripper.
  std::string run(const ExecutionStep& step, const std::function<bool()>& cancelled = {});

 private:
  void onJoints(const sensor_msgs::JointState& msg);

  ros::NodeHandle nh_;
  double service_timeout_s_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  actionlib::SimpleActionClient<rope_msgs::FollowTrajectoryAction> trajectory_client_;
  mutable std::mutex mutex_;
  std::optional<panda_model::JointVector> joints_;
  ros::Subscriber joints_sub_;  ///< last: its callback may come at once, on a spinner thread
};

/// ~pause_sim_while_planning: pauses the simulator (sim/pause) for its lifetime or until lift().
/// A simulator without the service, one that does not answer within `timeout_s` of wall time, or
/// one that refuses, is logged and the planner goes on.
class SimPause {
 public:
  /// @param service sim/pause, or "" when pausing is off
  SimPause(ros::NodeHandle& nh, const std::string& service, double timeout_s);
  ~SimPause() { lift(); }
  SimPause(const SimPause&) = delete;
  SimPause& operator=(const SimPause&) = delete;
  void lift() const;

 private:
  bool call(bool pause) const;
  ros::NodeHandle& nh_;
  std::string service_;
  double timeout_s_;
  mutable bool paused_ = false;
};

}  // namespace rope_mpc
