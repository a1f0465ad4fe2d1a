#include "rope_mpc/baseline_policies.h"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rope_mpc {

using rope_common::kNumRopePoints;
using rope_common::RopePoints;

RandomShootingPlanner::RandomShootingPlanner(int samples, CandidateParams params, unsigned seed,
                                             MppiPlanner::Reachable reachable)
    : samples_(samples), params_(std::move(params)), rng_(seed), reachable_(std::move(reachable)) {
  if (samples_ < 1) {
    throw std::invalid_argument("random shooting samples is " + std::to_string(samples_) +
                                ", expected >= 1");
  }
  params_.validate();
}

Plan RandomShootingPlanner::plan(const RopePoints& state, const RopePoints& goal,
                                 RolloutModel& model) {
  requireFinite(state, "state");
  requireFinite(goal, "goal");
  std::vector<int> reachable_nodes;
  for (int i = 0; i < kNumRopePoints; ++i) {
    if (!reachable_ || reachable_(state.row(i).transpose())) reachable_nodes.push_back(i);
  }
  if (reachable_nodes.empty()) {
    throw PlanningError(
        "no grasp candidate is reachable: the arm reaches none of the rope's nodes");
  }
  std::uniform_int_distribution<std::size_t> pick(0, reachable_nodes.size() - 1);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<int> nodes;
  std::vector<Displacements> sequences;
  for (int k = 0; k < samples_; ++k) {
    nodes.push_back(reachable_nodes[pick(rng_)]);
    Displacements actions(params_.horizon, 2);
    for (int t = 0; t < params_.horizon; ++t) {
      // Uniform on the disc: radius sqrt(u) a_max.
      const double r = params_.max_action_m * std::sqrt(unit(rng_));
      const double angle = 2.0 * M_PI * unit(rng_);
      actions.row(t) << r * std::cos(angle), r * std::sin(angle);
    }
    sequences.push_back(std::move(actions));
  }
  const std::vector<double> costs =
      checkedCosts(model, state, nodes, sequences, goal, "the samples");
  std::size_t best = 0;
  for (std::size_t k = 1; k < costs.size(); ++k)
    if (costs[k] < costs[best]) best = k;
  Plan plan;
  plan.grasp_node = nodes[best];
  plan.actions = sequences[best];
  plan.predicted_cost = costs[best];
  plan.rollouts = samples_;
  return plan;
}

Plan greedyPlan(const RopePoints& state, const RopePoints& goal, double max_action_m,
                const MppiPlanner::Reachable& reachable) {
  requireFinite(state, "state");
  requireFinite(goal, "goal");
  if (!(max_action_m > 0.0)) {
    throw std::invalid_argument("a_max is " + std::to_string(max_action_m) + ", expected > 0");
  }
  const RopePoints target = orientGoal(state, goal);
  int best = -1;
  double farthest = 0.0;
  for (int i = 0; i < kNumRopePoints; ++i) {
    if (reachable && !reachable(state.row(i).transpose())) continue;
    const double d = (target.row(i) - state.row(i)).norm();
    if (best < 0 || d > farthest) best = i, farthest = d;
  }
  if (best < 0) {
    throw PlanningError(
        "no grasp candidate is reachable: the arm reaches none of the rope's nodes");
  }
  if (farthest <= 0.0) throw PlanningError("every reachable node is on its goal already");
  Plan plan;
  plan.grasp_node = best;
  const Eigen::Vector2d toward = (target.row(best) - state.row(best)).transpose();
  plan.actions = Displacements(1, 2);
  plan.actions.row(0) = (toward * std::min(1.0, max_action_m / farthest)).transpose();
  plan.predicted_cost = std::numeric_limits<double>::quiet_NaN();
  return plan;
}

}  // namespace rope_mpc
