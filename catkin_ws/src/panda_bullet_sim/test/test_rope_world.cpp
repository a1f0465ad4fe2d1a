// Tests of panda_bullet_sim/rope_world.h: physical soundness over random actions, action accuracy,
// determinism, rejection of absurd requests.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "panda_bullet_sim/rope_world.h"

namespace panda_bullet_sim {
namespace {

using rope_common::Polyline;
using rope_common::RopePoints;

class RopeWorldTest : public ::testing::Test {
 protected:
  RopeParams params_;
};

TEST_F(RopeWorldTest, ResetToAGivenStateKeepsItsShape) {
  RopeWorld world(params_);
  Polyline arc(65, 2);
  for (int i = 0; i < 65; ++i) {
    const double t = M_PI * i / 64.0;  // a half circle of length 1 m: radius 1 / pi
    arc.row(i) << std::cos(t) / M_PI, std::sin(t) / M_PI - 0.15;
  }
  world.reset(arc);
  const RopePoints s = world.state();
  const RopePoints expected = rope_common::resampleToState(arc);
  EXPECT_LT(rope_common::averageDeviation(s, expected), 0.005);
  EXPECT_NEAR(world.currentLength(), 1.0, 0.02);
}

TEST_F(RopeWorldTest, HundredRandomActionsKeepTheRopeSound) {
  RopeWorld world(params_);
  std::mt19937_64 rng(42);
  world.resetRandom(rng);
  std::uniform_int_distribution<int> node(0, 64);
  std::uniform_real_distribution<double> length(0.01, 0.03), angle(-M_PI, M_PI);
  int done = 0;
  std::vector<double> errors;
  while (done < 100) {
    const int i = node(rng);
    const double l = length(rng), t = angle(rng);
    const Eigen::Vector2d d(l * std::cos(t), l * std::sin(t));
    const RopePoints before = world.state();
    if (((before.row(i).transpose() + d).cwiseAbs().array() > params_.workspace_m / 2).any())
      continue;
    ASSERT_NO_THROW(world.applyAction(i, d)) << "action " << done;
    ++done;
    EXPECT_NEAR(world.currentLength(), params_.length_m, 0.02 * params_.length_m) << done;
    const Polyline nodes = world.nodePositions();
    EXPECT_GE(nodes.col(2).minCoeff(), 0.0) << "a node under the table after action " << done;
    const Eigen::Vector2d moved = world.state().row(i).transpose() - before.row(i).transpose();
    errors.push_back((moved - d).norm());
  }
  // Released, the rope springs back a little until friction holds it: the grasped point ends
  // within 4 mm of its commanded displacement on average, and always within 15 mm.
  double sum = 0.0, worst = 0.0;
  for (double e : errors) sum += e, worst = std::max(worst, e);
  EXPECT_LT(sum / errors.size(), 0.004);
  EXPECT_LT(worst, 0.015);
  std::printf("grasped point off its commanded displacement: mean %.2f mm, worst %.2f mm\n",
              1000 * sum / errors.size(), 1000 * worst);
}

TEST_F(RopeWorldTest, SameSeedSameRope) {
  auto run = [&](unsigned seed) {
    RopeWorld world(params_);
    std::mt19937_64 rng(seed);
    world.resetRandom(rng);
    world.applyAction(10, {0.02, -0.01});
    world.applyAction(50, {-0.01, 0.025});
    return world.nodePositions();
  };
  const Polyline a = run(5), b = run(5), c = run(6);
  EXPECT_EQ(a, b);  // bit-identical
  EXPECT_NE(a, c);
}

TEST_F(RopeWorldTest, AbsurdRequestsAreRejectedNotSimulated) {
  params_.length_m = 0.8;  // starts straight along y, node 0 at y = -0.4
  RopeWorld world(params_);
  ASSERT_NEAR(world.state()(0, 1), -0.4, 0.01);
  const RopePoints before = world.state();
  EXPECT_THROW(world.applyAction(70, {0.01, 0.0}), std::invalid_argument);
  EXPECT_THROW(world.applyAction(-1, {0.01, 0.0}), std::invalid_argument);
  EXPECT_THROW(world.applyAction(10, {2.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(world.applyAction(10, {NAN, 0.0}), std::invalid_argument);
  EXPECT_THROW(world.applyAction(0, {0.0, -0.15}), std::invalid_argument);  // leaves the workspace
  EXPECT_EQ(world.state(), before);
  Polyline far(2, 2);
  far << 0.0, 0.0, 2.0, 0.0;
  EXPECT_THROW(world.reset(far), std::invalid_argument);
  EXPECT_THROW(world.reset(Polyline::Zero(3, 2)), std::invalid_argument);
  try {
    world.applyAction(70, {0.01, 0.0});
  } catch (const std::invalid_argument& error) {
    EXPECT_STREQ(error.what(), "action node is 70, expected 0..64");
  }
}

TEST_F(RopeWorldTest, InstabilityIsReportedNotReturned) {
  params_.max_stretch = 0.001;  // any pull on the rope now counts as a stretch
  params_.length_m = 0.8;       // starts straight along y
  RopeWorld world(params_);
  // Drag one end fast and far: the rope stretches past the tolerance.
  world.setGripperPosition(world.nodePositions().row(0).transpose());
  ASSERT_EQ(world.grasp(0.01), 0);
  bool raised = false;
  try {
    for (int k = 1; k <= 200; ++k) {
      world.setGripperPosition(Eigen::Vector3d(0.0, -0.5 - 0.002 * k, 0.05));
      world.step();
    }
    world.checkStable();
  } catch (const RopeStretchError& error) {  // a RopeInstabilityError that says it was a pull
    raised = true;
    EXPECT_NE(std::string(error.what()).find("stretched"), std::string::npos) << error.what();
  }
  EXPECT_TRUE(raised);
}

TEST_F(RopeWorldTest, MoreSimulationNodesStillGiveA65PointState) {
  params_.num_nodes = 129;
  RopeWorld world(params_);
  EXPECT_EQ(world.nodePositions().rows(), 129);
  world.applyAction(32, {0.0, 0.02});
  EXPECT_EQ(world.state().rows(), 65);
}

}  // namespace
}  // namespace panda_bullet_sim
