#include "rope_mpc/mppi_planner.h"

#include <cmath>
#include <numeric>

#include <gtest/gtest.h>

using rope_common::kNumRopePoints;
using rope_common::RopePoints;
using rope_mpc::Displacements;
using rope_mpc::MppiParams;
using rope_mpc::MppiPlanner;

namespace {

/// A test double of the learned dynamics: the grasped node moves by the displacement and the
/// others follow with weight exp(-|i - node| / 6); cost as the dynamics server defines it (sum of
/// the direction-agnostic average deviations over the steps plus the last one).
class FollowerDynamics : public rope_mpc::RolloutModel {
 public:
  std::vector<double> costs(const RopePoints& start, const std::vector<int>& nodes,
                            const std::vector<Displacements>& sequences,
                            const RopePoints& goal) override {
    ++calls;
    std::vector<double> out;
    for (size_t k = 0; k < sequences.size(); ++k) {
      RopePoints state = start;
      double cost = 0.0, last = 0.0;
      for (int t = 0; t < sequences[k].rows(); ++t) {
        state = step(state, nodes[k], sequences[k].row(t).transpose());
        last = deviation(state, goal);
        cost += last;
      }
      out.push_back(cost + last);
    }
    return out;
  }

  static RopePoints step(const RopePoints& state, int node, const Eigen::Vector2d& delta) {
    RopePoints next = state;
    for (int i = 0; i < kNumRopePoints; ++i) {
      next.row(i) += std::exp(-std::abs(i - node) / 6.0) * delta.transpose();
    }
    return next;
  }

  static double deviation(const RopePoints& a, const RopePoints& b) {
    const RopePoints r = b.colwise().reverse();
    return std::min((a - b).rowwise().norm().mean(), (a - r).rowwise().norm().mean());
  }

  int calls = 0;
};

class FailingDynamics : public rope_mpc::RolloutModel {
 public:
  std::vector<double> costs(const RopePoints&, const std::vector<int>&,
                            const std::vector<Displacements>&, const RopePoints&) override {
    throw std::runtime_error("service /dynamics/rollout is not available");
  }
};

RopePoints straightRope(double y) {
  RopePoints p;
  for (int i = 0; i < kNumRopePoints; ++i) p.row(i) << -0.3 + 0.6 * i / 64.0, y;
  return p;
}

}  // namespace

TEST(MppiWeights, SumToOneAndGoToTheCheapestSampleAsLambdaShrinks) {
  const std::vector<double> costs = {0.31, 0.30, 0.35, 0.302};
  for (double lambda : {1.0, 0.01, 1e-3, 1e-5}) {
    const auto w = rope_mpc::mppiWeights(costs, lambda);
    EXPECT_NEAR(std::accumulate(w.begin(), w.end(), 0.0), 1.0, 1e-12);
    for (double x : w) EXPECT_GE(x, 0.0);
  }
  const auto wide = rope_mpc::mppiWeights(costs, 100.0);
  EXPECT_NEAR(wide[0], 0.25, 1e-3);  // a large lambda: nearly uniform
  const auto sharp = rope_mpc::mppiWeights(costs, 1e-5);
  EXPECT_NEAR(sharp[1], 1.0, 1e-12);
  EXPECT_LT(sharp[3], 1e-12);
  EXPECT_THROW(rope_mpc::mppiWeights({0.1, NAN}, 0.01), std::invalid_argument);
  EXPECT_THROW(rope_mpc::mppiWeights({0.1}, 0.0), std::invalid_argument);
  EXPECT_THROW(rope_mpc::mppiWeights({}, 0.01), std::invalid_argument);
}

TEST(MppiWeights, TheWeightedAverageOfSequences) {
  Displacements a = Displacements::Constant(3, 2, 1.0), b = Displacements::Constant(3, 2, 3.0);
  EXPECT_TRUE(
      rope_mpc::weightedAverage({a, b}, {0.25, 0.75}).isApprox(Displacements::Constant(3, 2, 2.5)));
}

TEST(MppiPlanner, PlansOneBatchOf990AndMovesTheRopeTowardTheGoal) {
  MppiParams params;
  MppiPlanner planner(params);
  FollowerDynamics model;
  RopePoints state = straightRope(0.0);
  RopePoints goal = straightRope(0.0);
  for (int i = 40; i < kNumRopePoints; ++i) goal(i, 1) += 0.004 * (i - 40);  // bend one end up
  const double before = FollowerDynamics::deviation(state, goal);
  const rope_mpc::Plan plan = planner.plan(state, goal, model);
  EXPECT_EQ(model.calls, 2);
  EXPECT_EQ(plan.rollouts, 33 * 30 + 33);
  ASSERT_EQ(plan.candidates.size(), 33u);
  EXPECT_EQ(plan.actions.rows(), 10);
  EXPECT_GE(plan.grasp_node, 44);  // the bent end is the one to move
  // Executing the plan's actions in the test double brings the rope closer to the goal.
  for (int t = 0; t < plan.actions.rows(); ++t) {
    state = FollowerDynamics::step(state, plan.grasp_node, plan.actions.row(t).transpose());
  }
  EXPECT_LT(FollowerDynamics::deviation(state, goal), 0.5 * before);
  // The chosen candidate has the lowest cost of them all.
  for (const auto& c : plan.candidates) EXPECT_GE(c.cost, plan.predicted_cost - 1e-12);
}

TEST(MppiPlanner, AReversedGoalGivesTheSamePlan) {
  RopePoints state = straightRope(0.0);
  RopePoints goal = straightRope(0.05);
  FollowerDynamics model;
  MppiPlanner a(MppiParams{}), b(MppiParams{});
  const auto forward = a.plan(state, goal, model);
  const auto reversed = b.plan(state, goal.colwise().reverse(), model);
  EXPECT_EQ(forward.grasp_node, reversed.grasp_node);
  EXPECT_TRUE(forward.actions.isApprox(reversed.actions, 1e-9));
}

TEST(MppiPlanner, UnreachableCandidatesAreDroppedAndNoneReachableIsAnError) {
  FollowerDynamics model;
  const RopePoints state = straightRope(0.0);
  const RopePoints goal = straightRope(0.05);
  // Only the left half of the table (x < 0) is reachable: nodes on the right are no candidates
  // and get no samples.
  MppiPlanner half(MppiParams{}, [](const Eigen::Vector2d& p) { return p.x() < 0.0; });
  const auto plan = half.plan(state, goal, model);
  EXPECT_LT(state(plan.grasp_node, 0), 0.0);
  ASSERT_EQ(plan.candidates.size(), 16u);  // nodes 0, 2, ..., 30
  for (const auto& c : plan.candidates) {
    EXPECT_LT(state(c.grasp_node, 0), 0.0);
    EXPECT_TRUE(c.reachable);
  }
  EXPECT_EQ(plan.rollouts, 16 * 30 + 16);
  // Starts within reach, but every averaged path to the goal (y = 0.05) leaves it.
  MppiPlanner low(MppiParams{}, [](const Eigen::Vector2d& p) { return p.y() < 0.03; });
  try {
    low.plan(state, goal, model);
    FAIL() << "no exception";
  } catch (const rope_mpc::PlanningError& error) {
    EXPECT_NE(std::string(error.what()).find("averaged gripper paths leave"), std::string::npos)
        << error.what();
  }
  MppiPlanner none(MppiParams{}, [](const Eigen::Vector2d&) { return false; });
  try {
    none.plan(state, goal, model);
    FAIL() << "no exception";
  } catch (const rope_mpc::PlanningError& error) {
    EXPECT_NE(std::string(error.what()).find("no grasp candidate is reachable"), std::string::npos);
  }
}

TEST(MppiPlanner, BadInputAndAFailingModelAreReportedWithTheReason) {
  FollowerDynamics model;
  MppiPlanner planner(MppiParams{});
  RopePoints state = straightRope(0.0);
  state(7, 1) = NAN;
  try {
    planner.plan(state, straightRope(0.0), model);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("state.points[7].y is nan"), std::string::npos)
        << error.what();
  }
  FailingDynamics failing;
  try {
    planner.plan(straightRope(0.0), straightRope(0.05), failing);
    FAIL() << "no exception";
  } catch (const rope_mpc::PlanningError& error) {
    EXPECT_NE(std::string(error.what()).find("/dynamics/rollout is not available"),
              std::string::npos);
  }
  MppiParams bad;
  bad.lambda_m = 0.0;
  EXPECT_THROW(MppiPlanner{bad}, std::invalid_argument);
  bad = MppiParams();
  bad.samples_per_node = 0;
  EXPECT_THROW(MppiPlanner{bad}, std::invalid_argument);
}
