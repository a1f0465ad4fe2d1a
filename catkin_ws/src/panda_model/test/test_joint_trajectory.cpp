// Tests of panda_model/joint_trajectory.h: each refusal with its reason, and sampling.
#include <gtest/gtest.h>

#include "panda_model/joint_trajectory.h"

namespace panda_model {
namespace {

JointTrajectory twoPoints(double dq, double dt) {
  TrajectoryPoint a, b;
  a.positions = PandaLimits::ready();
  a.time_from_start_s = 0.0;
  b.positions = PandaLimits::ready();
  b.positions[0] += dq;
  b.time_from_start_s = dt;
  return JointTrajectory({a, b});
}

TEST(JointTrajectoryTest, AcceptsAFeasibleTrajectoryAndSamplesIt) {
  const JointTrajectory trajectory = twoPoints(0.5, 1.0);
  ASSERT_TRUE(trajectory.check(PandaLimits::ready()).ok());
  EXPECT_NEAR(trajectory.sample(PandaLimits::ready(), 0.5)[0], 0.25, 1e-12);
  EXPECT_NEAR(trajectory.sample(PandaLimits::ready(), 5.0)[0], 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(trajectory.duration(), 1.0);
}

TEST(JointTrajectoryTest, RefusesWhatBreaksTheLimits) {
  const JointVector start = PandaLimits::ready();
  auto too_fast = twoPoints(0.5, 0.1).check(start);  // 5 rad/s
  EXPECT_EQ(too_fast.error, TrajectoryError::kVelocityLimit);
  EXPECT_NE(too_fast.message.find("panda_joint1 at 5 rad/s, limit 2.175"), std::string::npos)
      << too_fast.message;
  auto too_far = twoPoints(4.0, 10.0).check(start);
  EXPECT_EQ(too_far.error, TrajectoryError::kPositionLimit);
  EXPECT_NE(too_far.message.find("panda_joint1 is 4 rad"), std::string::npos) << too_far.message;
  JointTrajectory backwards = twoPoints(0.1, 1.0);
  auto points = backwards.points();
  points[1].time_from_start_s = 0.0;
  EXPECT_EQ(JointTrajectory(points).check(start).error, TrajectoryError::kInvalidTiming);
  points = twoPoints(0.1, 1.0).points();
  points[1].velocities = {0, 0, 0, 3.0, 0, 0, 0};
  EXPECT_EQ(JointTrajectory(points).check(start).error, TrajectoryError::kVelocityLimit);
  points[1].velocities = {0, 0};
  EXPECT_EQ(JointTrajectory(points).check(start).error, TrajectoryError::kInvalidJoints);
  JointVector elsewhere = start;
  elsewhere[2] += 0.3;
  EXPECT_EQ(twoPoints(0.1, 1.0).check(elsewhere).error, TrajectoryError::kStartMismatch);
  EXPECT_EQ(JointTrajectory().check(start).error, TrajectoryError::kInvalidJoints);
}

}  // namespace
}  // namespace panda_model
