// Franka Panda kinematics: forward kinematics from Franka's modified (Craig) DH table, and inverse
// kinematics for a top-down gripper pose (TCP position and yaw) within Franka's joint limits.
// ROS-free; frames: `panda_link0` (the robot base) unless a method says `table`.
#pragma once

#include <array>
#include <optional>
#include <stdexcept>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace panda_model {

constexpr int kPandaJoints = 7;
using JointVector = Eigen::Matrix<double, kPandaJoints, 1>;

/// The joints' names in franka_ros and on /joint_states, in JointVector order.
inline constexpr const char* kJointNames[kPandaJoints] = {
    "panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4",
    "panda_joint5", "panda_joint6", "panda_joint7"};

/// Franka's documented joint limits (radians, rad/s).
struct PandaLimits {
  static JointVector positionMin();
  static JointVector positionMax();
  static JointVector velocityMax();
  /// q = (0, -pi/4, 0, -3 pi/4, 0, pi/2, pi/4): the "ready" pose, TCP pointing down.
  static JointVector ready();
};

/// An inverse kinematics request that has no solution within the joint limits.
class UnreachableError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class PandaKinematics {
 public:
  /// @param base_in_table pose of panda_link0 in the `table` frame
  explicit PandaKinematics(const Eigen::Isometry3d& base_in_table = Eigen::Isometry3d::Identity());

  const Eigen::Isometry3d& baseInTable() const { return base_in_table_; }

  /// Poses of links 1..7 and the flange in panda_link0 (index 0 = link 1, 7 = flange).
  std::array<Eigen::Isometry3d, kPandaJoints + 1> linkPoses(const JointVector& q) const;
  /// The flange rotated -pi/4 about its z axis (the Franka Hand's mounting), in panda_link0.
  Eigen::Isometry3d handPose(const JointVector& q) const;
  /// The tool centre point, 0.1034 m along the hand's z axis, in panda_link0.
  Eigen::Isometry3d tcpPose(const JointVector& q) const;
  /// The TCP pose in `table`.
  Eigen::Isometry3d tcpPoseInTable(const JointVector& q) const;

  /// The top-down TCP orientation with yaw `yaw_rad` about the base z axis (TCP z pointing down).
  static Eigen::Matrix3d topDownRotation(double yaw_rad);

  /// Joint angles that put the TCP at `tcp_m` (metres, panda_link0) pointing straight down with
  /// yaw `yaw_rad` (a parallel gripper is symmetric, so yaw + pi is accepted as the same pose and
  /// the one nearer `seed` is taken). Damped least squares from `seed`, with the joints kept
  /// within their limits. Throws UnreachableError naming the pose and the remaining error.
  JointVector inverseTopDown(const Eigen::Vector3d& tcp_m, double yaw_rad,
                             const JointVector& seed = PandaLimits::ready()) const;
  /// The same with `tcp_m` in the `table` frame.
  JointVector inverseTopDownInTable(const Eigen::Vector3d& tcp_m, double yaw_rad,
                                    const JointVector& seed = PandaLimits::ready()) const;

  /// Empty when q is within the position limits, else the first violation, e.g.
  /// "panda_joint4 is -0.01 rad, limits -3.0718 to -0.0698".
  static std::optional<std::string> positionLimitViolation(const JointVector& q);

  static constexpr double kTcpOffsetM = 0.1034;  ///< TCP beyond the hand flange, metres

 private:
  std::optional<JointVector> solve(const Eigen::Isometry3d& target, const JointVector& seed,
                                   double* residual) const;
  Eigen::Isometry3d base_in_table_;
};

}  // namespace panda_model
