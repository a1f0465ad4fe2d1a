// Tests of rope_common/rope_msgs_conversions.h: round trips and rejection of malformed messages.
#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "rope_common/rope_msgs_conversions.h"

namespace rope_common {
namespace {

RopePoints straightRope() {
  RopePoints points;
  for (int i = 0; i < kNumRopePoints; ++i) points.row(i) << -0.5 + i / 64.0, 0.1;
  return points;
}

/// Expects `call` to throw MessageError whose text contains `needle`.
template <typename Call>
void expectMessageError(Call call, const std::string& needle) {
  try {
    call();
    ADD_FAILURE() << "no MessageError, expected one mentioning '" << needle << "'";
  } catch (const MessageError& error) {
    EXPECT_NE(std::string(error.what()).find(needle), std::string::npos)
        << "message was: " << error.what();
  }
}

class RopeStateConversionTest : public ::testing::Test {
 protected:
  RopePoints points_ = straightRope();
  rope_msgs::RopeState msg_ = eigenToRopeState(points_, ros::Time(12, 5));
};

TEST_F(RopeStateConversionTest, RoundTripKeepsPointsStampAndFrame) {
  EXPECT_EQ(msg_.header.frame_id, "table");
  EXPECT_EQ(msg_.header.stamp, ros::Time(12, 5));
  ASSERT_EQ(msg_.points.size(), 65u);
  EXPECT_DOUBLE_EQ(msg_.points[64].x, 0.5);
  EXPECT_TRUE(ropeStateToEigen(msg_).isApprox(points_, 0.0));
  EXPECT_EQ(ropeStateConfidence(msg_).size(), 0);
}

TEST_F(RopeStateConversionTest, ConfidenceRoundTrips) {
  const Eigen::VectorXd confidence = Eigen::VectorXd::LinSpaced(65, 0.0, 1.0);
  const auto msg = eigenToRopeState(points_, ros::Time(1), confidence);
  EXPECT_TRUE(ropeStateConfidence(msg).isApprox(confidence, 1e-6));
}

TEST_F(RopeStateConversionTest, RejectsWrongPointCount) {
  msg_.points.pop_back();
  expectMessageError([&] { ropeStateToEigen(msg_); },
                     "RopeState.points has 64 points, expected 65");
}

TEST_F(RopeStateConversionTest, RejectsNaNAndNamesThePoint) {
  msg_.points[17].y = std::numeric_limits<double>::quiet_NaN();
  expectMessageError([&] { ropeStateToEigen(msg_, "goal"); }, "goal.points[17].y is nan");
}

TEST_F(RopeStateConversionTest, RejectsInfinity) {
  msg_.points[3].z = std::numeric_limits<double>::infinity();
  expectMessageError([&] { validateRopeState(msg_); }, "points[3].z is inf");
}

TEST_F(RopeStateConversionTest, RejectsOtherFrameButAcceptsLeadingSlash) {
  msg_.header.frame_id = "/table";
  EXPECT_NO_THROW(validateRopeState(msg_));
  msg_.header.frame_id = "camera_optical";
  expectMessageError([&] { validateRopeState(msg_); },
                     "header.frame_id is 'camera_optical', expected 'table'");
}

TEST_F(RopeStateConversionTest, RejectsBadConfidence) {
  msg_.confidence = {0.5F, 0.5F};
  expectMessageError([&] { validateRopeState(msg_); }, "confidence has 2 values, expected 0 or 65");
  msg_.confidence.assign(65, 0.5F);
  msg_.confidence[9] = 1.5F;
  expectMessageError([&] { validateRopeState(msg_); }, "confidence[9] is 1.5");
}

TEST_F(RopeStateConversionTest, EigenToMessageRejectsNonFinitePoints) {
  points_(4, 0) = std::numeric_limits<double>::infinity();
  expectMessageError([&] { eigenToRopeState(points_, ros::Time(0)); }, "points[4].x is inf");
}

TEST(RopeActionConversionTest, RoundTrip) {
  const RopeActionData action{32, Eigen::Vector2d(0.02, -0.01)};
  const auto msg = ropeActionToMsg(action);
  EXPECT_EQ(msg.grasp_node, 32);
  const auto back = ropeActionFromMsg(msg);
  EXPECT_EQ(back.grasp_node, 32);
  EXPECT_TRUE(back.displacement_m.isApprox(action.displacement_m));
}

TEST(RopeActionConversionTest, RejectsNodeOutOfRangeAndNaN) {
  rope_msgs::RopeAction msg;
  msg.grasp_node = 70;
  expectMessageError([&] { ropeActionFromMsg(msg); },
                     "RopeAction.grasp_node is 70, expected 0..64");
  msg.grasp_node = -1;
  expectMessageError([&] { ropeActionFromMsg(msg); }, "grasp_node is -1");
  msg.grasp_node = 3;
  msg.displacement_y_m = std::nan("");
  expectMessageError([&] { ropeActionFromMsg(msg); }, "RopeAction.displacement_y_m is nan");
  expectMessageError(
      [] {
        ropeActionToMsg({100000, Eigen::Vector2d::Zero()});
      },
      "action.grasp_node is 100000");
}

TEST(ActionPlanConversionTest, ChecksActionsAndPredictedStates) {
  rope_msgs::ActionPlan plan;
  plan.actions.push_back(ropeActionToMsg({1, Eigen::Vector2d(0.01, 0.0)}));
  plan.actions.push_back(ropeActionToMsg({63, Eigen::Vector2d(0.0, 0.02)}));
  const auto actions = actionPlanActions(plan);
  ASSERT_EQ(actions.size(), 2u);
  EXPECT_EQ(actions[1].grasp_node, 63);
  plan.predicted_states.push_back(eigenToRopeState(straightRope(), ros::Time(0)));
  expectMessageError([&] { actionPlanActions(plan); },
                     "predicted_states has 1 states, expected 0 or one per action (2)");
  plan.predicted_states.clear();
  plan.actions[1].grasp_node = 65;
  expectMessageError([&] { actionPlanActions(plan); }, "ActionPlan.actions[1].grasp_node is 65");
}

class RolloutConversionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    batch_.start = straightRope();
    batch_.goal = RopePoints(straightRope().array() + 0.05);
    batch_.grasp_nodes.resize(3, 2);
    batch_.grasp_nodes << 0, 2, 4, 6, 8, 64;
    batch_.displacements_m.resize(6, 2);
    for (int i = 0; i < 6; ++i) batch_.displacements_m.row(i) << 0.001 * i, -0.002 * i;
  }
  RolloutBatch batch_;
};

TEST_F(RolloutConversionTest, RequestRoundTripKeepsSequenceMajorLayout) {
  const auto request = rolloutRequestToMsg(batch_);
  EXPECT_EQ(request.num_sequences, 3u);
  EXPECT_EQ(request.horizon, 2u);
  // Action t = 1 of sequence k = 2 sits at k * T + t = 5.
  EXPECT_EQ(request.grasp_nodes[5], 64);
  EXPECT_FLOAT_EQ(request.displacements_m[2 * 5 + 1], -0.010F);
  const auto back = rolloutRequestFromMsg(request);
  EXPECT_EQ(back.grasp_nodes, batch_.grasp_nodes);
  EXPECT_TRUE(back.displacements_m.isApprox(batch_.displacements_m, 1e-6));
  ASSERT_TRUE(back.goal.has_value());
  EXPECT_TRUE(back.goal->isApprox(*batch_.goal, 1e-12));
}

TEST_F(RolloutConversionTest, GoalIsOptional) {
  batch_.goal.reset();
  EXPECT_FALSE(rolloutRequestFromMsg(rolloutRequestToMsg(batch_)).goal.has_value());
}

TEST_F(RolloutConversionTest, RejectsInconsistentLengthsAndBadValues) {
  auto request = rolloutRequestToMsg(batch_);
  auto bad = request;
  bad.grasp_nodes.pop_back();
  expectMessageError([&] { rolloutRequestFromMsg(bad); },
                     "Rollout.grasp_nodes has 5 values, expected num_sequences * horizon = 6");
  bad = request;
  bad.displacements_m.push_back(0.0F);
  expectMessageError([&] { rolloutRequestFromMsg(bad); }, "Rollout.displacements_m has 13 values");
  bad = request;
  bad.grasp_nodes[4] = 99;
  expectMessageError([&] { rolloutRequestFromMsg(bad); }, "Rollout.grasp_nodes[4] is 99");
  bad = request;
  bad.displacements_m[7] = std::numeric_limits<float>::quiet_NaN();
  expectMessageError([&] { rolloutRequestFromMsg(bad); }, "Rollout.displacements_m[7] is nan");
  bad = request;
  bad.horizon = 0;
  expectMessageError([&] { rolloutRequestFromMsg(bad); }, "Rollout.horizon is 0");
  bad = request;
  bad.goal.points.resize(10);
  expectMessageError([&] { rolloutRequestFromMsg(bad); }, "Rollout.goal.points has 10 points");
}

TEST(RolloutResponseTest, UnpacksCostsAndStates) {
  rope_msgs::Rollout::Response response;
  response.success = true;
  response.costs = {0.5F, 0.25F};
  response.predicted_states_m.assign(2 * 3 * 65 * 2, 0.0F);
  // Point 7 after action t = 2 of sequence k = 1: ((1 * 3 + 2) * 65 + 7) * 2 (+1 for y).
  response.predicted_states_m[((1 * 3 + 2) * 65 + 7) * 2 + 1] = 0.125F;
  const auto result = rolloutResponseFromMsg(response, 2, 3, true, true);
  EXPECT_DOUBLE_EQ(result.costs[1], 0.25);
  ASSERT_EQ(result.states.size(), 6u);
  EXPECT_DOUBLE_EQ(result.states[1 * 3 + 2](7, 1), 0.125);
  EXPECT_DOUBLE_EQ(result.states[1 * 3 + 2](7, 0), 0.0);
}

TEST(RolloutResponseTest, RejectsFailureAndWrongLengths) {
  rope_msgs::Rollout::Response response;
  response.success = false;
  response.message = "model not loaded";
  expectMessageError([&] { rolloutResponseFromMsg(response, 1, 1, true, false); },
                     "Rollout failed: model not loaded");
  response.success = true;
  response.costs = {1.0F};
  expectMessageError([&] { rolloutResponseFromMsg(response, 2, 1, true, false); },
                     "Rollout.costs has 1 values, expected num_sequences = 2");
  expectMessageError([&] { rolloutResponseFromMsg(response, 1, 1, true, true); },
                     "Rollout.predicted_states_m has 0 values");
}

}  // namespace
}  // namespace rope_common
