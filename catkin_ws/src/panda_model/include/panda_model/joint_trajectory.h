// A Panda joint trajectory as the simulator executes it: checked against Franka's joint position
// and velocity limits before the first point runs, then sampled by linear interpolation.
// ROS-free (sim_node converts trajectory_msgs/JointTrajectory to this).
#pragma once

#include <string>
#include <vector>

#include "panda_model/panda_kinematics.h"

namespace panda_model {

struct TrajectoryPoint {
  JointVector positions = JointVector::Zero();  ///< radians
  std::vector<double> velocities;               ///< empty or 7 values, rad/s
  double time_from_start_s = 0.0;
};

/// Why a trajectory is refused (the FollowTrajectory result codes).
enum class TrajectoryError {
  kNone = 0,
  kInvalidJoints = -1,
  kInvalidTiming = -2,
  kPositionLimit = -3,
  kVelocityLimit = -4,
  kStartMismatch = -5,
};

struct TrajectoryCheck {
  TrajectoryError error = TrajectoryError::kNone;
  std::string message;  ///< names the point, the joint and the value
  bool ok() const { return error == TrajectoryError::kNone; }
};

class JointTrajectory {
 public:
  JointTrajectory() = default;
  explicit JointTrajectory(std::vector<TrajectoryPoint> points) : points_(std::move(points)) {}

  /// Every check before execution: at least one point, strictly increasing finite times, finite
  /// positions within the limits, given velocities within the limits, the velocity each segment
  /// implies (from `start` to the first point, then point to point) within the limits (1 %
  /// slack for rounding), and a first point at time 0 that is where the arm is (1e-3 rad).
  TrajectoryCheck check(const JointVector& start) const;
  /// The joints at `t_s` after the start, from `start` through the points (linear), clamped to
  /// the last point after the end.
  JointVector sample(const JointVector& start, double t_s) const;
  double duration() const { return points_.empty() ? 0.0 : points_.back().time_from_start_s; }
  const std::vector<TrajectoryPoint>& points() const { return points_; }

 private:
  std::vector<TrajectoryPoint> points_;
};

}  // namespace panda_model
