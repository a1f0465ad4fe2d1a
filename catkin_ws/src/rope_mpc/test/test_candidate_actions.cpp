#include "rope_mpc/candidate_actions.h"

#include <cmath>

#include <gtest/gtest.h>

using rope_mpc::CandidateParams;
using rope_mpc::Displacements;
using rope_mpc::SequenceNoise;

namespace {

Eigen::Vector2d endPoint(const Displacements& actions) {
  return actions.colwise().sum().transpose();
}

}  // namespace

TEST(CandidateActions, InitialActionsPointAtTheGoalAtEightTenthsOfTheMaximum) {
  CandidateParams params;                               // a_max 3 cm, horizon 10
  const Eigen::Vector2d from(0.1, -0.2), to(0.5, 0.1);  // 0.5 m away: beyond 10 x 2.4 cm
  const Displacements a = rope_mpc::initialSequence(from, to, params);
  ASSERT_EQ(a.rows(), 10);
  const Eigen::Vector2d e1 = (to - from).normalized();
  for (int t = 0; t < 10; ++t) {
    EXPECT_NEAR(a.row(t).norm(), 0.024, 1e-12);
    EXPECT_NEAR(a.row(t).dot(e1.transpose()), 0.024, 1e-12);
  }
}

TEST(CandidateActions, ANearGoalClipsTheLastActionsSoTheNodeLandsOnIt) {
  CandidateParams params;
  const Eigen::Vector2d from(0.0, 0.0), to(0.03, 0.04);  // 5 cm: 2 full steps and 0.2 cm
  const Displacements a = rope_mpc::initialSequence(from, to, params);
  EXPECT_TRUE((from + endPoint(a)).isApprox(to, 1e-12));
  EXPECT_NEAR(a.row(0).norm(), 0.024, 1e-12);
  EXPECT_NEAR(a.row(1).norm(), 0.024, 1e-12);
  EXPECT_NEAR(a.row(2).norm(), 0.002, 1e-12);
  for (int t = 3; t < 10; ++t) EXPECT_EQ(a.row(t).norm(), 0.0);
  const Displacements none = rope_mpc::initialSequence(to, to, params);
  EXPECT_EQ(none.norm(), 0.0);
}

TEST(CandidateActions, TheCurveTermBendsThePathButLeavesTheEndPoint) {
  CandidateParams params;
  params.max_action_m = 1.0;  // no action is shortened: the pure curve term
  const Eigen::Vector2d from(0.0, 0.0), to(1.0, 0.0);
  const Displacements initial = rope_mpc::initialSequence(from, to, params);
  const Eigen::Vector2d e1(1.0, 0.0);
  SequenceNoise curve;
  curve.delta_c_m = 0.05;
  const Displacements bent = rope_mpc::perturbSequence(initial, e1, curve, params);
  EXPECT_LT((endPoint(bent) - endPoint(initial)).norm(), 1e-12);
  // The path leaves the straight line on the way: the largest sideways excursion is
  // delta_c * sum_{t <= H/2} cos((t - 1/2) pi / H) (3.196... * 0.05 m for H = 10).
  double lateral = 0.0, at = 0.0;
  for (int t = 0; t < 10; ++t) {
    at += bent(t, 1);
    lateral = std::max(lateral, std::abs(at));
  }
  double expected = 0.0;
  for (int t = 1; t <= 5; ++t) expected += std::cos((t - 0.5) * M_PI / 10);
  EXPECT_NEAR(lateral, 0.05 * expected, 1e-12);
  // The paper's literal phase cos(t pi / H) would move the end point by -delta_c e2.
  double literal = 0.0;
  for (int t = 1; t <= 10; ++t) literal += std::cos(t * M_PI / 10);
  EXPECT_NEAR(literal, -1.0, 1e-12);
  // delta_x, delta_y move the end point by horizon * (delta_x, delta_y).
  SequenceNoise shift;
  shift.delta_x_m = 0.001;
  shift.delta_y_m = -0.002;
  const Displacements moved = rope_mpc::perturbSequence(initial, e1, shift, params);
  EXPECT_TRUE((endPoint(moved) - endPoint(initial)).isApprox(Eigen::Vector2d(0.01, -0.02), 1e-12));
}

TEST(CandidateActions, SequencesAreSeededNoLongerThanTheMaximumAndStartWithTheHeuristic) {
  CandidateParams params;
  std::mt19937 a(7), b(7);
  const Eigen::Vector2d from(0.0, 0.0), to(0.3, 0.2);
  const auto first = rope_mpc::candidateSequences(from, to, 30, params, a);
  const auto second = rope_mpc::candidateSequences(from, to, 30, params, b);
  ASSERT_EQ(first.size(), 30u);
  EXPECT_TRUE(first[0].isApprox(rope_mpc::initialSequence(from, to, params)));
  for (size_t k = 0; k < first.size(); ++k) {
    EXPECT_TRUE(first[k].isApprox(second[k]));
    for (int t = 0; t < first[k].rows(); ++t) EXPECT_LE(first[k].row(t).norm(), 0.03 + 1e-12);
  }
  EXPECT_GT((first[1] - first[0]).norm(), 1e-4);
}

TEST(CandidateActions, BadParametersAreRefusedWithTheField) {
  CandidateParams params;
  params.max_action_m = -0.01;
  try {
    params.validate();
    FAIL() << "no exception";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("max_action_m is -0.01"), std::string::npos)
        << error.what();
  }
  params = CandidateParams();
  params.horizon = 0;
  EXPECT_THROW(params.validate(), std::invalid_argument);
  std::mt19937 rng(0);
  EXPECT_THROW(rope_mpc::candidateSequences({0, 0}, {1, 0}, 0, CandidateParams(), rng),
               std::invalid_argument);
}
