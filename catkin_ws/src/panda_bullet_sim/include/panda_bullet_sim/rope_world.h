// A Bullet soft-body rope lying on a box-shaped table, with a kinematic gripper body that grasps
// one node through an anchor. ROS-free; used by the dataset generator, the benchmark and sim_node.
#pragma once

#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "panda_bullet_sim/rope_mechanics.h"
#include "panda_bullet_sim/rope_params.h"
#include "rope_common/rope_geometry.h"
#include "rope_common/rope_state.h"

class btBroadphaseInterface;
class btCollisionDispatcher;
class btRigidBody;
class btSequentialImpulseConstraintSolver;
class btSoftBody;
class btSoftBodyRigidBodyCollisionConfiguration;
class btSoftRigidDynamicsWorld;
class btDefaultMotionState;
class btCollisionShape;

namespace panda_bullet_sim {

/// The simulation became unstable (stretched or exploded rope, a node under the table, NaN); the
/// state is not to be used. what() says which check failed, with the values.
class RopeInstabilityError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The rope is finite and on the table but stretched beyond `max_stretch`: pulled too hard (an
/// arm that drags it against the table's friction), not a diverged simulation.
class RopeStretchError : public RopeInstabilityError {
 public:
  using RopeInstabilityError::RopeInstabilityError;
};

/// What one scripted action did.
struct ActionReport {
  int sim_node = -1;         ///< simulation node that was grasped
  double simulated_s = 0.0;  ///< simulated time of the whole action, seconds
  int steps = 0;             ///< physics steps
  bool settled = false;      ///< every node slower than settle_speed_mps at the end
};

/// A recorded TCP path (rope_msgs/ExecutedAction): positions (metres, `table`) at increasing
/// times, the gripper closing at grasp_time_s and opening at release_time_s (seconds on the path's
/// clock). With from_s and until_s (the observations before and after the action), the replay
/// covers that whole interval, the gripper held at the path's ends outside it, and does not settle
/// at the end: the rope goes on moving after an action as long as it did when it was recorded.
struct GripperPath {
  std::vector<double> time_s;
  std::vector<Eigen::Vector3d> tcp_m;
  double grasp_time_s = 0.0;
  double release_time_s = 0.0;
  double from_s = std::numeric_limits<double>::quiet_NaN();   ///< NaN: from time_s.front()
  double until_s = std::numeric_limits<double>::quiet_NaN();  ///< NaN: to time_s.back(), settle

  bool empty() const { return time_s.empty(); }
  /// Throws std::invalid_argument naming what is wrong: fewer than 2 samples, as many times as
  /// positions, times that do not increase, values that are not finite, or a grasp and release
  /// not in order within the path's times, a from_s after the first time or an until_s before
  /// the last (when given).
  void validate() const;
  /// The TCP at time t: linear between samples, held before the first and after the last.
  Eigen::Vector3d at(double t) const;
};

class RopeWorld {
 public:
  /// Builds the world and a straight rope along the table's y axis. Throws std::invalid_argument
  /// for invalid parameters.
  explicit RopeWorld(const RopeParams& params);
  ~RopeWorld();
  RopeWorld(const RopeWorld&) = delete;
  RopeWorld& operator=(const RopeWorld&) = delete;

  const RopeParams& params() const { return params_; }

  /// Lays the rope along a planar polyline (x, y in metres, `table`; any number of points >= 2),
  /// scaled about its centroid to the rope's length, at rest, and (with `settle`) lets it settle.
  /// Throws std::invalid_argument for a degenerate or non-finite polyline, or one outside the
  /// workspace.
  void reset(const rope_common::Polyline& planar, bool settle = true);
  /// Lays the rope along a random b-spline with 6 control points inside the workspace.
  void resetRandom(std::mt19937_64& rng);
  /// Lays the rope along a random b-spline near the one resetRandom(start_rng) lays: its control
  /// points each moved by up to `radius_m` (rope_common::perturbedBSplineRope), drawn from `rng`.
  /// For start/goal pairs a given distance apart. Throws std::invalid_argument for radius_m < 0.
  void resetRandomNear(std::mt19937_64& start_rng, std::mt19937_64& rng, double radius_m);

  /// One action (paper Sec. IV-A): grasp state point `node` (0..64), lift it by grasp_height_m,
  /// move it by `displacement_m` (metres, `table`) at no more than max_speed_mps, lower it,
  /// release it, settle. Throws std::invalid_argument for a node out of range, a displacement
  /// that is not finite or longer than max_displacement_m, or a target outside the workspace;
  /// throws RopeInstabilityError when the simulation fails.
  ActionReport applyAction(int node, const Eigen::Vector2d& displacement_m);
  /// One action as an arm carried it out: the gripper placed at the path's first position and
  /// moved along it, one physics step at a time, from from_s (or the first time) to until_s; at
  /// grasp_time_s it grasps the node nearest the TCP, wherever it is (the recorded grasp found the
  /// rope), and at release_time_s lets go; without until_s the rope settles at the path's end.
  /// report.sim_node is the grasped node. Throws
  /// std::invalid_argument for an invalid path and RopeInstabilityError when the simulation fails.
  ActionReport followPath(const GripperPath& path);

  /// The 65-point state, x and y in metres: the simulation nodes resampled at 65 equal steps of
  /// the rope's rest length (with 65 nodes, the nodes themselves).
  rope_common::RopePoints state() const;
  /// Simulation node positions, num_nodes x 3, metres, `table`.
  rope_common::Polyline nodePositions() const;
  /// Current rope length along its nodes, metres.
  double currentLength() const;
  /// Whether the rope is stretched beyond `max_stretch` (what checkStable() reports).
  bool stretched() const;
  /// Fastest node speed, m/s.
  double maxNodeSpeed() const;
  /// Simulated seconds since construction.
  double simTime() const { return sim_time_s_; }

  // --- Low level, for an externally driven gripper (sim_node's kinematic Panda) -------------
  /// Moves the gripper body (TCP, metres, `table`); it reaches the pose in the next step.
  void setGripperPosition(const Eigen::Vector3d& tcp_m);
  Eigen::Vector3d gripperPosition() const;
  /// Anchors the simulation node nearest the gripper if it is within `capture_radius_m`;
  /// returns the grasped state point index (0..64) or -1.
  int grasp(double capture_radius_m);
  /// Releases whatever is grasped.
  void release();
  /// Clamps simulation nodes first..last (inclusive) where they are, as a clamp on the table
  /// would: fixed in place until unclamp(). Throws std::invalid_argument for a range
  /// outside 0..num_nodes-1.
  void clamp(int first, int last);
  void unclamp();
  /// State point index (0..64) grasped now, or -1.
  int graspedNode() const;
  /// Advances the physics by one step of time_step_s (`substeps` Bullet steps, each with the
  /// bending and friction forces). Throws RopeInstabilityError.
  void step();
  /// Steps until settled or settle_timeout_s; returns whether it settled.
  bool settle();
  /// Throws RopeInstabilityError unless the rope is finite and above the table top (where it is
  /// over the table), and
  /// RopeStretchError (a RopeInstabilityError) when it is stretched beyond `max_stretch`.
  void checkStable() const;

 private:
  void buildRope(const rope_common::Polyline& nodes_xyz);
  void moveGripperTo(const Eigen::Vector3d& target, ActionReport& report);
  void placeGripper(const Eigen::Vector3d& tcp_m);
  void applyRopeForces(double step_s);
  void setLinkRestLengths();
  bool anchored(int sim_node) const;
  int simNodeOfStatePoint(int node) const;

  RopeParams params_;
  std::unique_ptr<btSoftBodyRigidBodyCollisionConfiguration> collision_config_;
  std::unique_ptr<btCollisionDispatcher> dispatcher_;
  std::unique_ptr<btBroadphaseInterface> broadphase_;
  std::unique_ptr<btSequentialImpulseConstraintSolver> solver_;
  std::unique_ptr<btSoftRigidDynamicsWorld> world_;
  std::unique_ptr<btCollisionShape> table_shape_;
  std::unique_ptr<btRigidBody> table_;
  std::unique_ptr<btCollisionShape> gripper_shape_;
  std::unique_ptr<btDefaultMotionState> gripper_motion_;
  std::unique_ptr<btRigidBody> gripper_;
  btSoftBody* rope_ = nullptr;  // owned here, registered with world_
  std::unique_ptr<BendingStep> bending_;
  Eigen::VectorXd masses_;          // node masses, kg
  std::vector<double> x_, v_, dv_;  // applyRopeForces' buffers: positions, velocities, changes
  std::vector<bool> held_;
  int clamped_first_ = -1, clamped_last_ = -2;
  int grasped_sim_node_ = -1;
  double sim_time_s_ = 0.0;
  long steps_since_check_ = 0;
};

}  // namespace panda_bullet_sim
