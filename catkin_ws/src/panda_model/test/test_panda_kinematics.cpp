// Tests of panda_model/panda_kinematics.h: a known pose, IK against FK, limits.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "panda_model/panda_kinematics.h"

namespace panda_model {
namespace {

TEST(PandaKinematicsTest, ReadyPosePutsTheTcpAtItsKnownPlacePointingDown) {
  const PandaKinematics kinematics;
  const Eigen::Isometry3d tcp = kinematics.tcpPose(PandaLimits::ready());
  EXPECT_NEAR(tcp.translation().x(), 0.307, 1e-3);
  EXPECT_NEAR(tcp.translation().y(), 0.0, 1e-3);
  EXPECT_NEAR(tcp.translation().z(), 0.487, 1e-3);
  EXPECT_NEAR(tcp.linear().col(2).z(), -1.0, 1e-9);  // z axis down
  // The flange is 0.1034 m above the TCP, the first joint 0.333 m above the base.
  EXPECT_NEAR(kinematics.linkPoses(PandaLimits::ready())[7].translation().z(), 0.5904, 1e-3);
  EXPECT_NEAR(kinematics.linkPoses(PandaLimits::ready())[0].translation().z(), 0.333, 1e-12);
}

TEST(PandaKinematicsTest, ZeroPoseFromTheDhTable) {
  // At q = 0 the arm stands up: flange at x = 0.088, z = 0.333 + 0.316 + 0.384 - 0.107.
  const PandaKinematics kinematics;
  const Eigen::Vector3d flange = kinematics.linkPoses(JointVector::Zero())[7].translation();
  EXPECT_NEAR(flange.x(), 0.088, 1e-9);
  EXPECT_NEAR(flange.y(), 0.0, 1e-9);
  EXPECT_NEAR(flange.z(), 0.926, 1e-9);
}

TEST(PandaKinematicsTest, InverseThenForwardReturnsThePose) {
  const PandaKinematics kinematics;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> x(0.3, 0.65), y(-0.35, 0.35), z(0.02, 0.3),
      yaw(-M_PI, M_PI);
  for (int k = 0; k < 40; ++k) {
    const Eigen::Vector3d target(x(rng), y(rng), z(rng));
    const double psi = yaw(rng);
    const JointVector q = kinematics.inverseTopDown(target, psi);
    EXPECT_FALSE(PandaKinematics::positionLimitViolation(q).has_value());
    const Eigen::Isometry3d tcp = kinematics.tcpPose(q);
    EXPECT_LT((tcp.translation() - target).norm(), 1e-4) << k;
    EXPECT_NEAR(tcp.linear().col(2).z(), -1.0, 1e-6) << k;
    // Yaw or yaw + pi (the gripper is symmetric): the x axes are parallel.
    const Eigen::Vector3d x_axis = tcp.linear().col(0);
    EXPECT_NEAR(std::abs(x_axis.dot(Eigen::Vector3d(std::cos(psi), std::sin(psi), 0))), 1.0, 1e-6);
  }
}

TEST(PandaKinematicsTest, TableFrameUsesTheBasePose) {
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() << -0.6, 0.1, 0.0;
  base.rotate(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  const PandaKinematics kinematics(base);
  const Eigen::Vector3d target(-0.1, 0.2, 0.05);
  const JointVector q = kinematics.inverseTopDownInTable(target, 0.5);
  EXPECT_LT((kinematics.tcpPoseInTable(q).translation() - target).norm(), 1e-4);
}

TEST(PandaKinematicsTest, UnreachablePoseThrowsWithTheReason) {
  const PandaKinematics kinematics;
  try {
    kinematics.inverseTopDown(Eigen::Vector3d(1.5, 0.0, 0.05), 0.0);
    FAIL() << "no UnreachableError";
  } catch (const UnreachableError& error) {
    EXPECT_NE(std::string(error.what()).find("(1.5, 0, 0.05)"), std::string::npos) << error.what();
  }
  EXPECT_THROW(kinematics.inverseTopDown(Eigen::Vector3d(0.0, 0.0, -0.5), 0.0), UnreachableError);
  EXPECT_THROW(kinematics.inverseTopDown(Eigen::Vector3d(NAN, 0.0, 0.1), 0.0), UnreachableError);
}

TEST(PandaKinematicsTest, LimitViolationNamesJointAndValue) {
  JointVector q = PandaLimits::ready();
  EXPECT_FALSE(PandaKinematics::positionLimitViolation(q).has_value());
  q[3] = -0.01;
  const auto violation = PandaKinematics::positionLimitViolation(q);
  ASSERT_TRUE(violation.has_value());
  EXPECT_NE(violation->find("panda_joint4 is -0.01 rad"), std::string::npos) << *violation;
}

}  // namespace
}  // namespace panda_model
