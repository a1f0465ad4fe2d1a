// Tests of rope_mpc/baseline_policies.h against a model whose cost is known in closed form.
#include "rope_mpc/baseline_policies.h"

#include <cmath>

#include <gtest/gtest.h>

namespace rope_mpc {
namespace {

using rope_common::kNumRopePoints;
using rope_common::RopePoints;

/// Cost of a sequence: the distance of its summed displacement from (0.05, 0) plus 0.001 times
/// the grasp node, so the best sample of a batch can be found independently.
class SumModel : public RolloutModel {
 public:
  std::vector<double> costs(const RopePoints&, const std::vector<int>& nodes,
                            const std::vector<Displacements>& sequences,
                            const RopePoints&) override {
    std::vector<double> out;
    for (std::size_t k = 0; k < sequences.size(); ++k) {
      const Eigen::Vector2d sum = sequences[k].colwise().sum().transpose();
      out.push_back((sum - Eigen::Vector2d(0.05, 0.0)).norm() + 0.001 * nodes[k]);
    }
    last_nodes = nodes;
    last_sequences = sequences;
    last_costs = out;
    return out;
  }
  std::vector<int> last_nodes;
  std::vector<Displacements> last_sequences;
  std::vector<double> last_costs;
};

RopePoints straightRope(double y) {
  RopePoints p;
  for (int i = 0; i < kNumRopePoints; ++i) p.row(i) << -0.3 + 0.6 * i / 64.0, y;
  return p;
}

TEST(RandomShooting, SamplesWithinTheDiscAndTakesTheCheapest) {
  SumModel model;
  CandidateParams params;
  RandomShootingPlanner planner(990, params, 3,
                                [](const Eigen::Vector2d& p) { return p.x() < 0.0; });
  const Plan plan = planner.plan(straightRope(0.0), straightRope(0.05), model);
  ASSERT_EQ(model.last_sequences.size(), 990u);
  std::size_t best = 0;
  for (std::size_t k = 0; k < model.last_costs.size(); ++k) {
    if (model.last_costs[k] < model.last_costs[best]) best = k;
    EXPECT_LT(straightRope(0.0)(model.last_nodes[k], 0), 0.0) << "an unreachable node was sampled";
    EXPECT_EQ(model.last_sequences[k].rows(), params.horizon);
    EXPECT_LE(model.last_sequences[k].rowwise().norm().maxCoeff(), params.max_action_m + 1e-12);
  }
  EXPECT_EQ(plan.grasp_node, model.last_nodes[best]);
  EXPECT_TRUE(plan.actions.isApprox(model.last_sequences[best]));
  EXPECT_DOUBLE_EQ(plan.predicted_cost, model.last_costs[best]);
  // Uniform over the disc: about a quarter of the actions within half the radius.
  double inner = 0, all = 0;
  for (const auto& s : model.last_sequences)
    for (int t = 0; t < s.rows(); ++t, ++all) inner += s.row(t).norm() < params.max_action_m / 2;
  EXPECT_NEAR(inner / all, 0.25, 0.02);
}

TEST(Greedy, DragsTheFarthestReachableNodeStraightTowardItsGoal) {
  RopePoints state = straightRope(0.0), goal = straightRope(0.0);
  goal(60, 1) = 0.10;  // node 60 is farthest, but beyond reach below
  goal(10, 1) = 0.02;  // node 10: 2 cm, less than a_max
  goal(20, 1) = -0.05;
  Plan plan = greedyPlan(state, goal, 0.03);
  EXPECT_EQ(plan.grasp_node, 60);
  EXPECT_NEAR(plan.actions(0, 1), 0.03, 1e-12);  // a_max toward the goal
  EXPECT_NEAR(plan.actions(0, 0), 0.0, 1e-12);
  plan = greedyPlan(state, goal, 0.03, [](const Eigen::Vector2d& p) { return p.x() < 0.2; });
  EXPECT_EQ(plan.grasp_node, 20);
  EXPECT_NEAR(plan.actions(0, 1), -0.03, 1e-12);
  plan = greedyPlan(state, goal, 0.03, [](const Eigen::Vector2d& p) { return p.x() < -0.15; });
  EXPECT_EQ(plan.grasp_node, 10);
  EXPECT_NEAR(plan.actions(0, 1), 0.02, 1e-12);  // the whole way when closer than a_max
  EXPECT_THROW(greedyPlan(state, state, 0.03), PlanningError);
  EXPECT_THROW(greedyPlan(state, goal, 0.03, [](const Eigen::Vector2d&) { return false; }),
               PlanningError);
}

}  // namespace
}  // namespace rope_mpc
