// Tests of rope_mpc/trial_controller.h: when a trial ends, the policy, the failed-grasp memory.
#include "rope_mpc/trial_controller.h"

#include <stdexcept>

#include <gtest/gtest.h>

namespace rope_mpc {
namespace {

using rope_common::kNumRopePoints;
using rope_common::RopePoints;

RopePoints straight(double y_m) {
  RopePoints points(kNumRopePoints, 2);
  for (int i = 0; i < kNumRopePoints; ++i) points.row(i) << -0.3 + 0.6 * i / 64.0, y_m;
  return points;
}

TrialParams params(int max_steps = 3, int max_failed = 2) {
  TrialParams p;
  p.goal_tolerance_m = 0.02;
  p.max_steps = max_steps;
  p.max_failed_actions = max_failed;
  p.failed_grasp_radius_m = 0.03;
  p.failed_grasp_memory = 2;
  return p;
}

TEST(TrialController, PlansWhileTheGoalIsFartherThanTheTolerance) {
  TrialController trial(params());
  const auto a = trial.assess(straight(0.0), straight(0.05));
  EXPECT_EQ(a.verdict, TrialController::Verdict::kPlan);
  EXPECT_NEAR(a.average_m, 0.05, 1e-12);
  EXPECT_NEAR(a.maximum_m, 0.05, 1e-12);
  EXPECT_FALSE(trial.done());
}

TEST(TrialController, ReachesTheGoalBelowTheTolerance) {
  TrialController trial(params());
  const auto a = trial.assess(straight(0.0), straight(0.019));
  EXPECT_EQ(a.verdict, TrialController::Verdict::kReached);
  EXPECT_EQ(a.message, "average deviation below ~goal_tolerance_m");
  EXPECT_TRUE(trial.done());
}

TEST(TrialController, StopsWhenTheStepBudgetIsSpent) {
  TrialController trial(params(2));
  for (int i = 0; i < 2; ++i) {
    ASSERT_EQ(trial.assess(straight(0.0), straight(0.1)).verdict, TrialController::Verdict::kPlan);
    trial.actionExecuted();
  }
  EXPECT_EQ(trial.steps(), 2);
  const auto a = trial.assess(straight(0.0), straight(0.1));
  EXPECT_EQ(a.verdict, TrialController::Verdict::kStopped);
  EXPECT_EQ(a.message, "~max_steps actions executed");
  EXPECT_TRUE(trial.done());
}

TEST(TrialController, ReachedIsCheckedBeforeTheBudget) {
  TrialController trial(params(0));
  EXPECT_EQ(trial.assess(straight(0.0), straight(0.0)).verdict, TrialController::Verdict::kReached);
}

TEST(TrialController, StopsAfterMaxFailedActionsInARow) {
  TrialController trial(params(10, 3));
  EXPECT_FALSE(trial.actionFailed());
  EXPECT_FALSE(trial.actionFailed());
  trial.actionExecuted();  // a success in between starts the count again
  EXPECT_EQ(trial.failedActions(), 0);
  EXPECT_FALSE(trial.actionFailed());
  EXPECT_FALSE(trial.actionFailed());
  EXPECT_TRUE(trial.actionFailed());
  EXPECT_TRUE(trial.done());
  EXPECT_EQ(trial.stopMessage(), "3 actions in a row failed (~max_failed_actions)");
  EXPECT_EQ(trial.steps(), 1);
}

TEST(TrialController, StopsWhenPlanningFailsForLongerThanTheOutageBound) {
  TrialParams p = params(10, 3);
  p.max_planning_outage_s = 5.0;
  TrialController trial(p);
  EXPECT_FALSE(trial.planFailed(100.0, "not there"));
  EXPECT_FALSE(trial.planFailed(104.0, "not there"));
  trial.planMade();  // a plan in between: the outage starts again
  EXPECT_FALSE(trial.planFailed(106.0, "not there"));
  EXPECT_FALSE(trial.planFailed(111.0, "not there"));  // 5 s: not more than the bound
  EXPECT_FALSE(trial.done());
  EXPECT_TRUE(trial.planFailed(111.5, "the service /dynamics/rollout is not there"));
  EXPECT_TRUE(trial.done());
  EXPECT_EQ(trial.stopMessage(),
            "planning failed for 5.5 s in a row (~max_planning_outage_s); the last time: the "
            "service /dynamics/rollout is not there");
  trial.startTrial(5, 0.01);  // a new goal: a new outage count
  EXPECT_FALSE(trial.done());
  EXPECT_FALSE(trial.planFailed(200.0, "not there"));
}

TEST(TrialController, ANewTrialStartsAgainWithItsOwnBudgetAndPolicy) {
  TrialController trial(params(1, 1));
  trial.actionExecuted();
  EXPECT_TRUE(trial.actionFailed());
  trial.startTrial(5, 0.01, "greedy");
  EXPECT_FALSE(trial.done());
  EXPECT_EQ(trial.steps(), 0);
  EXPECT_EQ(trial.failedActions(), 0);
  EXPECT_EQ(trial.maxSteps(), 5);
  EXPECT_DOUBLE_EQ(trial.goalToleranceM(), 0.01);
  EXPECT_EQ(trial.policy(), "greedy");
  trial.startTrial(5, 0.01);  // no policy given: the last one stays
  EXPECT_EQ(trial.policy(), "greedy");
}

TEST(TrialController, RefusesAnUnknownPolicyAndKeepsTheTrial) {
  TrialController trial(params(4));
  trial.actionExecuted();
  EXPECT_THROW(trial.startTrial(5, 0.01, "gradient"), std::invalid_argument);
  EXPECT_EQ(trial.policy(), "mppi");
  EXPECT_EQ(trial.steps(), 1);
  EXPECT_EQ(trial.maxSteps(), 4);
}

TEST(TrialController, RemembersAFailedGraspForTheConfiguredNumberOfPlans) {
  TrialController trial(params(10));
  const Eigen::Vector2d at(0.1, 0.2);
  trial.rememberFailedGrasp(at);
  EXPECT_TRUE(trial.nearFailedGrasp(at + Eigen::Vector2d(0.029, 0.0)));
  EXPECT_FALSE(trial.nearFailedGrasp(at + Eigen::Vector2d(0.031, 0.0)));
  // failed_grasp_memory 2: avoided in the next two plans, forgotten at the third
  for (int plan = 0; plan < 3; ++plan) {
    ASSERT_TRUE(trial.nearFailedGrasp(at)) << "plan " << plan;
    trial.assess(straight(0.0), straight(0.1));
  }
  EXPECT_FALSE(trial.nearFailedGrasp(at));
}

TEST(TrialParams, ValidateNamesTheParameterAndItsValue) {
  TrialParams p;
  p.max_failed_actions = 0;
  try {
    p.validate();
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("~max_failed_actions is 0"), std::string::npos);
  }
  p = TrialParams();
  p.goal_tolerance_m = -1.0;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = TrialParams();
  p.max_steps = -1;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = TrialParams();
  p.policy = "sideways";
  EXPECT_THROW(TrialController{p}, std::invalid_argument);
  EXPECT_THROW(checkedPolicy("MPPI"), std::invalid_argument);
  EXPECT_EQ(checkedPolicy("random_shooting"), "random_shooting");
}

}  // namespace
}  // namespace rope_mpc
