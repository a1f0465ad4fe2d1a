// The trial logic of mppi_node, ROS-free: when a trial is done (the goal within tolerance, the
// step budget spent, too many failed actions in a row, planning failing for too long), which
// policy plans, and the memory of
// grasps that failed, which the planners avoid for a few plans.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "rope_common/rope_state.h"

namespace rope_mpc {

/// The policies mppi_node can plan with.
/// Throws std::invalid_argument naming ~policy and the value when `policy` is none of them.
std::string checkedPolicy(const std::string& policy);

struct TrialParams {
  double goal_tolerance_m = 0.02;  ///< done when the average deviation is below this (m)
  int max_steps = 100;             ///< actions a trial may execute
  int max_failed_actions = 20;     ///< failed actions in a row that end a trial
  /// Seconds (wall) of planning failures without a plan in between that end a trial: the
  /// dynamics server dead or hung for that long (a restart takes some seconds).
  double max_planning_outage_s = 60.0;
  double failed_grasp_radius_m = 0.03;  ///< grasps this close to a failed one are avoided (m)
  int failed_grasp_memory = 3;          ///< for this many plans after the failure
  std::string policy = "mppi";          ///< mppi, random_shooting or greedy

  /// Throws std::invalid_argument naming the parameter (as ~name) and its value.
  void validate() const;
};

/// One trial at a time: a goal starts it, each observation is assessed before planning, each
/// action reported as executed or failed. Not thread-safe: the node serialises its calls.
class TrialController {
 public:
  enum class Verdict { kPlan, kReached, kStopped };
  struct Assessment {
    Verdict verdict = Verdict::kPlan;
    double average_m = 0.0;  ///< average deviation of the state from the goal (m)
    double maximum_m = 0.0;  ///< maximum deviation (m)
    std::string message;     ///< why the trial ended (empty for kPlan)
  };

  explicit TrialController(TrialParams params);

  /// A new goal: a new trial with this step budget and tolerance, and `policy` unless it is
  /// empty. Throws std::invalid_argument (and changes nothing) for a bad value.
  void startTrial(int max_steps, double goal_tolerance_m, const std::string& policy = "");

  /// Before a plan, with the goal in the state's ordering: kReached when the average deviation is
  /// below the tolerance, kStopped when the step budget is spent (either ends the trial), else
  /// kPlan, and the failed-grasp memory ages by one plan.
  Assessment assess(const rope_common::RopePoints& state, const rope_common::RopePoints& goal);

  /// An action was executed: one step more, and the failure count starts again.
  void actionExecuted();

  /// An action failed; returns true (and ends the trial) when this makes ~max_failed_actions in
  /// a row, with stopMessage() saying so.
  bool actionFailed();
  /// Planning failed (`why`) at `now_s` (wall seconds, any origin); returns true (and ends the
  /// trial) when planning has failed since more than ~max_planning_outage_s before, without a
  /// plan in between, with stopMessage() saying so.
  bool planFailed(double now_s, const std::string& why);
  /// A plan was made: the planning outage, if any, is over.
  void planMade() { planning_failed_since_s_ = -1.0; }
  /// Why the trial ended through actionFailed or planFailed.
  const std::string& stopMessage() const { return stop_message_; }

  /// A grasp at `point_m` (table frame) found no rope or could not be planned.
  void rememberFailedGrasp(const Eigen::Vector2d& point_m);
  /// Whether `point_m` is within ~failed_grasp_radius_m of a remembered failure.
  bool nearFailedGrasp(const Eigen::Vector2d& point_m) const;

  bool done() const { return done_; }
  int steps() const { return steps_; }
  int failedActions() const { return failed_actions_; }
  const std::string& policy() const { return params_.policy; }
  int maxSteps() const { return params_.max_steps; }
  double goalToleranceM() const { return params_.goal_tolerance_m; }

 private:
  TrialParams params_;
  int steps_ = 0;
  int failed_actions_ = 0;
  double planning_failed_since_s_ = -1.0;  ///< wall time of the first failure in a row, or -1
  bool done_ = false;
  std::string stop_message_;
  std::vector<std::pair<Eigen::Vector2d, int>> failed_grasps_;  ///< (table point, plans left)
};

}  // namespace rope_mpc
