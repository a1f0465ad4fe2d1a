// The executor's core (ROS-free): one rope action (grasp a point, move it, let go) becomes the
// gripper waypoints of paper Sec. IV-A, Ruckig motions between them under the Panda's Cartesian
// limits, and joint trajectories through inverse kinematics, every one checked against the
// joint limits before anything is sent. mppi_node sends the steps to the arm in order.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "panda_model/joint_trajectory.h"
#include "panda_model/panda_kinematics.h"
#include "rope_mpc/cartesian_motion.h"

namespace rope_mpc {

struct ExecutorParams {
  double approach_height_m = 0.10;       ///< TCP height above the table before and after an action
  double grasp_height_m = 0.006;         ///< TCP height at the grasp: the rope's axis (its radius)
  double lift_height_m = 0.02;           ///< lift while carrying (the datasets' grasp_height_m)
  double control_rate_hz = 100.0;        ///< joint trajectory samples per second
  CartesianLimits limits;                ///< Franka's Cartesian limits (free motion)
  double descend_speed_fraction = 0.25;  ///< limits scale going down to and up from the rope
  /// Limits scale while carrying the rope: 0.15 of 1.7 m/s peaks at 0.25 m/s, the speed the
  /// dynamics datasets were recorded at (panda_bullet_sim's max_speed_mps).
  double carry_speed_fraction = 0.15;
  /// After the retreat, move the TCP back to where it is in Franka's "ready" pose (high above the
  /// near edge of the workspace), so that the next image shows the rope and not the arm.
  bool return_to_rest = true;
  /// A move whose joint velocities would exceed Franka's limits is slowed (by the overshoot, then
  /// by its square) and planned again, at most this many times, before the action is refused.
  int max_retimes = 4;

  /// Throws std::invalid_argument naming the field for a value out of range.
  void validate() const;
};

/// One step of an action, in execution order.
struct ExecutionStep {
  enum class Kind { kMove, kGrasp, kRelease };
  Kind kind = Kind::kMove;
  std::string name;                         ///< "approach", "descend", "grasp", "carry", ...
  panda_model::JointTrajectory trajectory;  ///< kMove only: checked, first point at time 0
  std::vector<CartesianSample> cartesian;   ///< kMove only: the TCP motion it follows (`table`)
};

struct ExecutionPlan {
  std::vector<ExecutionStep> steps;
  panda_model::JointVector final_q = panda_model::JointVector::Zero();
  double duration_s = 0.0;  ///< the moves' total, seconds
};

/// The TCP's path of one action as the arm carried it out (rope_msgs/ExecutedAction), for
/// replaying it in the simulator: the samples of every move from "descend" to "retreat", each
/// laid at the time it was sent, and when the gripper closed and opened; times in seconds from
/// the descent's start. Moves before the descent ("approach", "unwind") and after the retreat
/// ("clear") are left out: they pass high above the rope.
class ExecutedPath {
 public:
  /// Adds step `step`, sent at `started_s` and done at `finished_s` (seconds on one clock, the
  /// ROS clock in mppi_node). Steps must come in execution order. Where a move is sent before the
  /// previous one's end on the clock (the clock's resolution), it is laid at that end.
  void record(const ExecutionStep& step, double started_s, double finished_s);
  /// A descent, a grasp, a release after it and at least two samples.
  bool complete() const;

  const std::vector<double>& times() const { return time_s_; }
  const std::vector<Eigen::Vector3d>& positions() const { return tcp_m_; }
  double graspTime() const { return grasp_time_s_; }
  double releaseTime() const { return release_time_s_; }
  /// The clock time of time 0 (the descent's start); NaN before it.
  double origin() const { return origin_s_; }

 private:
  double end() const { return time_s_.empty() ? 0.0 : time_s_.back(); }
  std::vector<double> time_s_;
  std::vector<Eigen::Vector3d> tcp_m_;
  double grasp_time_s_ = -1.0;
  double release_time_s_ = -1.0;
  double origin_s_ = std::numeric_limits<double>::quiet_NaN();
  bool done_ = false;  // the retreat recorded
};

/// An action that cannot be executed: the step, and why (a Ruckig result code, an IK failure, a
/// trajectory check that failed). Nothing of a refused plan is to be sent.
class ExecutionError : public std::runtime_error {
 public:
  enum class Cause { kMotion, kInverseKinematics, kTrajectoryCheck, kInput };
  ExecutionError(const std::string& what, Cause cause, int code = 0)
      : std::runtime_error(what), cause(cause), code(code) {}
  Cause cause;
  int code;  ///< Ruckig's result code (kMotion) or the FollowTrajectory error code
             ///< (kTrajectoryCheck)
};

class ActionExecutor {
 public:
  /// Throws std::invalid_argument for bad parameters.
  ActionExecutor(const panda_model::PandaKinematics& kinematics, ExecutorParams params);

  /// Every step of one action from joint angles `q_start`: approach (above the grasp point, the
  /// gripper turned to `yaw_rad`), descend, grasp, carry (lift by lift_height_m, across by
  /// `displacement_m`, down), release, retreat (up to approach height) and, with return_to_rest,
  /// clear (to the ready pose's TCP position and yaw, out of the camera's way). When no turn of
  /// the gripper can be reached from `q_start` (joint 7 wound to its limit, say, or the arm left
  /// low and turned where a stopped action ended), the plan starts with "unwind": a joint-space
  /// move to Franka's ready pose, at 30 % of the joint velocity limits, after a "retreat" straight
  /// up to approach height when the TCP is below it.
  /// @param grasp_point_m  the rope point to grasp, metres, frame `table`
  /// @param displacement_m where to move it, metres, frame `table`
  /// @param yaw_rad        gripper yaw about the table's z axis (fingers close across the rope
  ///                       when it is the rope's tangent direction + pi/2)
  /// Throws ExecutionError naming the step and the reason.
  ExecutionPlan plan(const Eigen::Vector2d& grasp_point_m, const Eigen::Vector2d& displacement_m,
                     double yaw_rad, const panda_model::JointVector& q_start) const;

  /// The arm out of the camera's way after an action that failed part-way (a grasp that found
  /// no rope, an aborted carry): straight up to approach height if below it ("retreat"), then
  /// "clear" to the ready pose's TCP position and yaw; when that cannot be planned and the TCP
  /// is high enough, "unwind" (joint space) instead. Throws ExecutionError when none can.
  ExecutionPlan clearOut(const panda_model::JointVector& q) const;

  /// Whether the TCP can point down at `point_m` (`table`) at grasp and at approach height.
  /// Answered for the centre of the 1 cm cell the point lies in and cached (the planner asks for
  /// hundreds of points per step); not thread-safe.
  bool reachable(const Eigen::Vector2d& point_m) const;

  /// The TCP's yaw about the table's z axis at joint angles q.
  double tcpYaw(const panda_model::JointVector& q) const;

  const ExecutorParams& params() const { return params_; }
  const panda_model::PandaKinematics& kinematics() const { return kinematics_; }

 private:
  ExecutionPlan planWithYaw(const Eigen::Vector2d& grasp_point_m,
                            const Eigen::Vector2d& displacement_m, double yaw_rad,
                            const panda_model::JointVector& q_start) const;
  ExecutionPlan planWithYaws(const Eigen::Vector2d& grasp_point_m,
                             const Eigen::Vector2d& displacement_m, double yaw_rad,
                             const panda_model::JointVector& q_start) const;
  /// A checked joint-space move from `q` to Franka's ready pose (quintic in time, at rest at
  /// both ends); throws ExecutionError when the TCP would come below approach height.
  ExecutionStep unwind(const panda_model::JointVector& q) const;
  /// Straight up from `q` to approach height at the descent's speed; nothing when the TCP is
  /// there or above.
  std::optional<ExecutionStep> retreat(const panda_model::JointVector& q) const;
  /// retreat, then unwind: from anywhere above the table to the ready pose.
  std::vector<ExecutionStep> upAndUnwind(const panda_model::JointVector& q) const;
  /// Where the clear move ends: the ready pose's TCP position and its yaw, nearest `yaw`.
  Waypoint restFrom(double yaw) const;
  /// A checked joint trajectory from `q` (at rest at waypoints.front()) through `waypoints`.
  ExecutionStep move(const std::string& name, const std::vector<Waypoint>& waypoints,
                     const CartesianLimits& limits, const panda_model::JointVector& q) const;

  panda_model::PandaKinematics kinematics_;
  ExecutorParams params_;
  mutable std::unordered_map<std::int64_t, bool> reachable_cells_;
};

}  // namespace rope_mpc
