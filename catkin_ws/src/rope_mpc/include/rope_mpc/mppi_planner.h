// The MPPI planner of the paper's Appendix IV: per grasp candidate, heuristic sequences with
// exploration noise, rolled out in one batch through a dynamics model, averaged with weights
// exp(-(S_k - min S) / lambda), the averages rolled out again; the cheapest candidate wins.
#pragma once

#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "rope_common/rope_state.h"
#include "rope_mpc/candidate_actions.h"

namespace rope_mpc {

/// What the planner needs from the dynamics: the cost of each action sequence from a start state
/// toward a goal. In mppi_node this is one /dynamics/rollout request (cost: the sum over the steps
/// of the direction-agnostic average deviation from the goal plus final_weight times the last,
/// metres, as the dynamics server defines it).
class RolloutModel {
 public:
  virtual ~RolloutModel() = default;
  /// @param grasp_nodes  one node per sequence (0..64), held for all of its actions
  /// @param sequences    same count; each horizon x 2 displacements, metres
  /// @return one cost per sequence; throws std::runtime_error when the rollout fails
  virtual std::vector<double> costs(const rope_common::RopePoints& start,
                                    const std::vector<int>& grasp_nodes,
                                    const std::vector<Displacements>& sequences,
                                    const rope_common::RopePoints& goal) = 0;
};

/// A plan that could not be made, with the reason (no reachable candidate, a failed rollout).
class PlanningError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct MppiParams {
  CandidateParams candidates;
  int node_stride = 2;        ///< candidates: nodes 0, s, 2s, ... and node 64 (s = 2: 33 of 65)
  int samples_per_node = 30;  ///< sequences per candidate node
  double lambda_m = 0.01;     ///< MPPI temperature, in the cost's unit (metres)
  unsigned seed = 0;          ///< exploration noise generator

  /// Throws std::invalid_argument naming the field for a value out of range.
  void validate() const;
};

/// One candidate's outcome in a planning step.
struct CandidateResult {
  int grasp_node = 0;
  bool reachable = true;  ///< false: its averaged gripper path leaves the reachable region
  double cost = 0.0;      ///< cost of its averaged sequence (metres); NaN when unreachable
  Displacements actions;  ///< its weighted-average sequence
};

struct Plan {
  int grasp_node = 0;
  Displacements actions;        ///< horizon x 2, metres, execution order
  double predicted_cost = 0.0;  ///< the model's cost of `actions` (metres)
  std::vector<CandidateResult> candidates;
  int rollouts = 0;  ///< sequences sent to the model
};

/// Normalised MPPI weights w_k = exp(-(S_k - min S) / lambda) / sum. Throws
/// std::invalid_argument for no costs, a non-finite cost or lambda <= 0.
std::vector<double> mppiWeights(const std::vector<double>& costs, double lambda);

/// sum_k w_k sequences_k.
Displacements weightedAverage(const std::vector<Displacements>& sequences,
                              const std::vector<double>& weights);

/// `goal` in the ordering that fits `state` better (a rope has no preferred end).
rope_common::RopePoints orientGoal(const rope_common::RopePoints& state,
                                   const rope_common::RopePoints& goal);

/// Throws std::invalid_argument naming `name`, the point and the coordinate of a non-finite value.
void requireFinite(const rope_common::RopePoints& points, const std::string& name);

/// The model's costs, one per sequence; a failure or a wrong count is a PlanningError naming
/// `what` was rolled out (shared by every planner that rolls sequences out).
std::vector<double> checkedCosts(RolloutModel& model, const rope_common::RopePoints& state,
                                 const std::vector<int>& nodes,
                                 const std::vector<Displacements>& sequences,
                                 const rope_common::RopePoints& goal, const std::string& what);

class MppiPlanner {
 public:
  /// Reachability of a gripper position on the table (metres, frame `table`); empty: all.
  using Reachable = std::function<bool(const Eigen::Vector2d&)>;

  explicit MppiPlanner(MppiParams params, Reachable reachable = {});

  /// One planning step from `state` toward `goal` (both 65 points, frame `table`). Throws
  /// std::invalid_argument for a non-finite state or goal, PlanningError when no candidate is
  /// reachable or the model fails.
  Plan plan(const rope_common::RopePoints& state, const rope_common::RopePoints& goal,
            RolloutModel& model);

  const MppiParams& params() const { return params_; }

 private:
  bool pathReachable(const Eigen::Vector2d& start_m, const Displacements& actions) const;

  MppiParams params_;
  Reachable reachable_;
  std::mt19937 rng_;
};

}  // namespace rope_mpc
