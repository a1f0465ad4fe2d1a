#include "rope_mpc/mppi_planner.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rope_mpc {

using rope_common::kNumRopePoints;
using rope_common::RopePoints;

namespace {

void require(bool ok, const std::string& field, double value, const std::string& rule) {
  if (!ok) {
    throw std::invalid_argument(field + " is " + std::to_string(value) + ", expected " + rule);
  }
}

}  // namespace

void requireFinite(const RopePoints& points, const std::string& name) {
  for (int i = 0; i < kNumRopePoints; ++i) {
    for (int c = 0; c < 2; ++c) {
      if (!std::isfinite(points(i, c))) {
        throw std::invalid_argument(name + ".points[" + std::to_string(i) + "]." +
                                    (c == 0 ? "x" : "y") + " is " + std::to_string(points(i, c)));
      }
    }
  }
}

std::vector<double> checkedCosts(RolloutModel& model, const RopePoints& state,
                                 const std::vector<int>& nodes,
                                 const std::vector<Displacements>& sequences,
                                 const RopePoints& goal, const std::string& what) {
  std::vector<double> costs;
  try {
    costs = model.costs(state, nodes, sequences, goal);
  } catch (const std::exception& error) {
    throw PlanningError("rollout of " + what + " failed: " + error.what());
  }
  if (costs.size() != sequences.size()) {
    throw PlanningError("the dynamics answered " + std::to_string(costs.size()) + " costs for " +
                        std::to_string(sequences.size()) + " sequences");
  }
  return costs;
}

double meanDistance(const RopePoints& a, const RopePoints& b) {
  return (a - b).rowwise().norm().mean();
}

void MppiParams::validate() const {
  candidates.validate();
  require(node_stride >= 1 && node_stride < kNumRopePoints, "node_stride", node_stride, "in 1..64");
  require(samples_per_node >= 1, "samples_per_node", samples_per_node, ">= 1");
  require(std::isfinite(lambda_m) && lambda_m > 0.0, "lambda_m", lambda_m, "> 0");
}

std::vector<double> mppiWeights(const std::vector<double>& costs, double lambda) {
  if (costs.empty()) throw std::invalid_argument("costs is empty");
  require(std::isfinite(lambda) && lambda > 0.0, "lambda", lambda, "> 0");
  for (size_t k = 0; k < costs.size(); ++k) {
    require(std::isfinite(costs[k]), "costs[" + std::to_string(k) + "]", costs[k], "a finite cost");
  }
  const double best = *std::min_element(costs.begin(), costs.end());
  std::vector<double> weights(costs.size());
  double total = 0.0;
  for (size_t k = 0; k < costs.size(); ++k) {
    weights[k] = std::exp(-(costs[k] - best) / lambda);  // the best sample has weight 1
    total += weights[k];
  }
  for (double& w : weights) w /= total;
  return weights;
}

Displacements weightedAverage(const std::vector<Displacements>& sequences,
                              const std::vector<double>& weights) {
  if (sequences.empty() || sequences.size() != weights.size()) {
    throw std::invalid_argument("weightedAverage: " + std::to_string(sequences.size()) +
                                " sequences and " + std::to_string(weights.size()) + " weights");
  }
  Displacements mean = Displacements::Zero(sequences.front().rows(), 2);
  for (size_t k = 0; k < sequences.size(); ++k) mean += weights[k] * sequences[k];
  return mean;
}

RopePoints orientGoal(const RopePoints& state, const RopePoints& goal) {
  const RopePoints reversed = goal.colwise().reverse();
  return meanDistance(state, reversed) < meanDistance(state, goal) ? reversed : goal;
}

MppiPlanner::MppiPlanner(MppiParams params, Reachable reachable)
    : params_(std::move(params)), reachable_(std::move(reachable)), rng_(params_.seed) {
  params_.validate();
}

bool MppiPlanner::pathReachable(const Eigen::Vector2d& start_m,
                                const Displacements& actions) const {
  if (!reachable_) return true;
  Eigen::Vector2d at = start_m;
  if (!reachable_(at)) return false;
  for (int t = 0; t < actions.rows(); ++t) {
    at += actions.row(t).transpose();
    if (!reachable_(at)) return false;
  }
  return true;
}

Plan MppiPlanner::plan(const RopePoints& state, const RopePoints& goal, RolloutModel& model) {
  requireFinite(state, "state");
  requireFinite(goal, "goal");
  const RopePoints target = orientGoal(state, goal);
  std::vector<int> nodes;
  const auto add = [&](int i) {
    // A node the gripper cannot reach where it lies is no candidate: no samples for it.
    if (!reachable_ || reachable_(state.row(i).transpose())) nodes.push_back(i);
  };
  for (int i = 0; i < kNumRopePoints; i += params_.node_stride) add(i);
  if ((kNumRopePoints - 1) % params_.node_stride != 0) add(kNumRopePoints - 1);  // both ends
  if (nodes.empty()) {
    throw PlanningError(
        "no grasp candidate is reachable: the arm reaches none of the rope's nodes");
  }

  // Stage 1: samples_per_node sequences per node, all in one batch.
  std::vector<int> batch_nodes;
  std::vector<Displacements> batch;
  for (int node : nodes) {
    const auto sequences =
        candidateSequences(state.row(node).transpose(), target.row(node).transpose(),
                           params_.samples_per_node, params_.candidates, rng_);
    for (const auto& s : sequences) {
      batch_nodes.push_back(node);
      batch.push_back(s);
    }
  }
  const std::vector<double> costs =
      checkedCosts(model, state, batch_nodes, batch, goal, "the samples");

  // Stage 2: per node, the weighted average of its samples; the reachable ones rolled out again.
  Plan plan;
  plan.rollouts = static_cast<int>(batch.size());
  std::vector<int> average_nodes;
  std::vector<Displacements> averages;
  std::vector<size_t> average_index;
  const size_t per_node = static_cast<size_t>(params_.samples_per_node);
  for (size_t n = 0; n < nodes.size(); ++n) {
    std::vector<double> node_costs(costs.begin() + n * per_node,
                                   costs.begin() + (n + 1) * per_node);
    std::vector<Displacements> node_sequences(batch.begin() + n * per_node,
                                              batch.begin() + (n + 1) * per_node);
    CandidateResult result;
    result.grasp_node = nodes[n];
    try {
      result.actions = weightedAverage(node_sequences, mppiWeights(node_costs, params_.lambda_m));
    } catch (const std::invalid_argument& error) {
      throw PlanningError("node " + std::to_string(nodes[n]) + ": " + error.what());
    }
    result.reachable = pathReachable(state.row(nodes[n]).transpose(), result.actions);
    result.cost = std::numeric_limits<double>::quiet_NaN();
    if (result.reachable) {
      average_index.push_back(plan.candidates.size());
      average_nodes.push_back(nodes[n]);
      averages.push_back(result.actions);
    }
    plan.candidates.push_back(std::move(result));
  }
  if (averages.empty()) {
    throw PlanningError("no grasp candidate is reachable: all " + std::to_string(nodes.size()) +
                        " averaged gripper paths leave the reachable region");
  }
  const std::vector<double> average_costs =
      checkedCosts(model, state, average_nodes, averages, goal, "the averaged sequences");
  plan.rollouts += static_cast<int>(averages.size());
  size_t best = 0;
  for (size_t a = 0; a < averages.size(); ++a) {
    plan.candidates[average_index[a]].cost = average_costs[a];
    if (average_costs[a] < average_costs[best]) best = a;
  }
  plan.grasp_node = average_nodes[best];
  plan.actions = averages[best];
  plan.predicted_cost = average_costs[best];
  return plan;
}

}  // namespace rope_mpc
