// The two baselines the experiment compares MPPI with (issue: closed-loop experiments): random
// shooting over the same dynamics without the heuristic candidates, and a greedy policy that
// needs no model. ROS-free.
#pragma once

#include <random>

#include "rope_mpc/mppi_planner.h"

namespace rope_mpc {

/// Random shooting: `samples` sequences, each a node drawn uniformly from the reachable ones with
/// `horizon` displacements drawn uniformly from the disc of radius a_max, rolled out in one batch;
/// the cheapest sequence wins. Same model and sample count as MPPI, no heuristic, no averaging.
class RandomShootingPlanner {
 public:
  /// @param samples sequences per planning step (MPPI's: 33 nodes x 30 = 990)
  RandomShootingPlanner(int samples, CandidateParams params, unsigned seed,
                        MppiPlanner::Reachable reachable = {});

  /// Throws std::invalid_argument for a non-finite state or goal, PlanningError when no node is
  /// reachable or the model fails.
  Plan plan(const rope_common::RopePoints& state, const rope_common::RopePoints& goal,
            RolloutModel& model);

 private:
  int samples_;
  CandidateParams params_;
  std::mt19937 rng_;
  MppiPlanner::Reachable reachable_;
};

/// Greedy: the reachable node farthest from its goal position (goal in the better ordering) is
/// dragged straight toward it by min(a_max, its distance). One action; predicted_cost is NaN (no
/// model). Throws PlanningError when no node is reachable or the state is on the goal.
Plan greedyPlan(const rope_common::RopePoints& state, const rope_common::RopePoints& goal,
                double max_action_m, const MppiPlanner::Reachable& reachable = {});

}  // namespace rope_mpc
