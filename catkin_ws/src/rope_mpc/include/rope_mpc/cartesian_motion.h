// Time-optimal, jerk-limited straight-line gripper motions between waypoints (Ruckig), under the
// Panda's Cartesian limits. ROS-free; positions in the `table` frame, metres.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace rope_mpc {

/// Cartesian limits of the gripper. Defaults: Franka's documented Panda limits.
struct CartesianLimits {
  double max_velocity_mps = 1.7;
  double max_acceleration_mps2 = 13.0;
  double max_jerk_mps3 = 6500.0;
  double max_angular_velocity_radps = 2.5;
  double max_angular_acceleration_radps2 = 25.0;
  double max_angular_jerk_radps3 = 12500.0;

  /// Every limit times `fraction` (0 < fraction <= 1), e.g. to move slowly near the rope.
  CartesianLimits scaled(double fraction) const;
  /// Throws std::invalid_argument naming the field for a limit that is not positive and finite.
  void validate() const;
};

/// A gripper pose: the TCP position and its yaw about the table's z axis (pointing down).
struct Waypoint {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
};

/// The gripper's state at one instant of a motion.
struct CartesianSample {
  double time_s = 0.0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration_mps2 = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
  double yaw_rate_radps = 0.0;
};

/// A motion that could not be planned; `code` is Ruckig's result code (ruckig::Result).
class MotionError : public std::runtime_error {
 public:
  MotionError(const std::string& what, int code) : std::runtime_error(what), code(code) {}
  int code;
};

/// A straight-line motion from rest at one waypoint to rest at the next: Ruckig on two degrees of
/// freedom, the distance travelled along the line and the yaw, time-synchronised. Planning the
/// distance along the line (not x, y, z separately) keeps the speed, acceleration and jerk of the
/// translation, as vectors, within the limits rather than per axis.
class CartesianSegment {
 public:
  /// Throws MotionError with Ruckig's code when it cannot plan, std::invalid_argument for
  /// non-finite waypoints or bad limits.
  CartesianSegment(const Waypoint& from, const Waypoint& to, const CartesianLimits& limits);

  double duration() const { return duration_s_; }
  /// The state `t_s` after the segment's start (clamped to [0, duration]).
  CartesianSample at(double t_s) const;

 private:
  Waypoint from_;
  Eigen::Vector3d direction_ = Eigen::Vector3d::Zero();
  double length_m_ = 0.0;
  double duration_s_ = 0.0;
  struct Profile;  // Ruckig's trajectory, kept out of this header
  std::shared_ptr<const Profile> profile_;
};

/// The segments through `waypoints` (each from rest to rest), sampled every `period_s` from the
/// first waypoint's time 0, the last sample exactly at the end. Throws like CartesianSegment.
std::vector<CartesianSample> sampleMotion(const std::vector<Waypoint>& waypoints,
                                          const CartesianLimits& limits, double period_s);

}  // namespace rope_mpc
