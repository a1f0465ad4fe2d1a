#include "rope_mpc/cartesian_motion.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

using rope_mpc::CartesianLimits;
using rope_mpc::CartesianSegment;
using rope_mpc::Waypoint;

namespace {

Waypoint at(double x, double y, double z, double yaw = 0.0) {
  Waypoint w;
  w.position_m = Eigen::Vector3d(x, y, z);
  w.yaw_rad = yaw;
  return w;
}

}  // namespace

TEST(CartesianMotion, RandomSegmentsStayWithinTheCartesianLimits) {
  const CartesianLimits limits;  // Franka's: 1.7 m/s, 13 m/s^2, 6500 m/s^3; 2.5, 25, 12500 rad
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> pos(-0.5, 0.5), yaw(-1.5, 1.5);
  const double dt = 2e-4;
  for (int trial = 0; trial < 20; ++trial) {
    const Waypoint a = at(pos(rng), pos(rng), 0.3 + 0.2 * pos(rng), yaw(rng));
    const Waypoint b = at(pos(rng), pos(rng), 0.3 + 0.2 * pos(rng), yaw(rng));
    const CartesianSegment segment(a, b, limits);
    ASSERT_GT(segment.duration(), 0.0);
    Eigen::Vector3d previous_acc = Eigen::Vector3d::Zero();
    for (double t = 0.0; t <= segment.duration(); t += dt) {
      const auto s = segment.at(t);
      EXPECT_LE(s.velocity_mps.norm(), limits.max_velocity_mps * (1 + 1e-9));
      EXPECT_LE(s.acceleration_mps2.norm(), limits.max_acceleration_mps2 * (1 + 1e-9));
      EXPECT_LE(std::abs(s.yaw_rate_radps), limits.max_angular_velocity_radps * (1 + 1e-9));
      // Jerk by finite differences of a piecewise-linear acceleration never exceeds the limit.
      if (t > 0.0) {
        EXPECT_LE((s.acceleration_mps2 - previous_acc).norm() / dt,
                  limits.max_jerk_mps3 * (1 + 1e-6));
      }
      previous_acc = s.acceleration_mps2;
      // The motion stays on the straight line from a to b.
      const Eigen::Vector3d off = s.position_m - a.position_m;
      const Eigen::Vector3d line = (b.position_m - a.position_m).normalized();
      EXPECT_LT((off - off.dot(line) * line).norm(), 1e-9);
    }
    const auto start = segment.at(0.0), end = segment.at(segment.duration());
    EXPECT_LT((start.position_m - a.position_m).norm(), 1e-12);
    EXPECT_LT((end.position_m - b.position_m).norm(), 1e-9);
    EXPECT_NEAR(end.yaw_rad, b.yaw_rad, 1e-9);
    EXPECT_LT(end.velocity_mps.norm(), 1e-9);
    EXPECT_LT(std::abs(end.yaw_rate_radps), 1e-9);
  }
}

TEST(CartesianMotion, ALongMoveTakesTheTimeOptimalDuration) {
  // Rest to rest over 1 m reaching both limits: T = L / v + v / a + a / j.
  const CartesianLimits limits;
  const CartesianSegment segment(at(0, 0, 0.2), at(0.6, 0.8, 0.2), limits);
  EXPECT_NEAR(segment.duration(), 1.0 / 1.7 + 1.7 / 13.0 + 13.0 / 6500.0, 1e-6);
  const CartesianSegment slow(at(0, 0, 0.2), at(0.6, 0.8, 0.2), limits.scaled(0.1));
  EXPECT_NEAR(slow.duration(), 1.0 / 0.17 + 0.17 / 1.3 + 1.3 / 650.0, 1e-6);
}

TEST(CartesianMotion, SampledWaypointsPassThroughEveryWaypointAtRest) {
  const std::vector<Waypoint> path = {at(0.3, 0.0, 0.2), at(0.3, 0.0, 0.05), at(0.33, 0.02, 0.05),
                                      at(0.33, 0.02, 0.2, 0.3)};
  const auto samples = rope_mpc::sampleMotion(path, CartesianLimits().scaled(0.2), 0.01);
  ASSERT_GT(samples.size(), 4u);
  for (size_t k = 1; k < samples.size(); ++k) {
    EXPECT_GT(samples[k].time_s, samples[k - 1].time_s);
    EXPECT_LE(samples[k].time_s - samples[k - 1].time_s, 0.01 + 1e-12);
  }
  int at_waypoints = 0;
  for (const auto& s : samples) {
    for (const auto& w : path) {
      if ((s.position_m - w.position_m).norm() < 1e-9 && std::abs(s.yaw_rad - w.yaw_rad) < 1e-9) {
        ++at_waypoints;
        EXPECT_LT(s.velocity_mps.norm(), 1e-9);
      }
    }
  }
  EXPECT_EQ(at_waypoints, 4);
}

TEST(CartesianMotion, BadInputAndRuckigErrorsAreReported) {
  CartesianLimits limits;
  limits.max_jerk_mps3 = 0.0;
  try {
    CartesianSegment(at(0, 0, 0), at(1, 0, 0), limits);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("max_jerk_mps3 is 0"), std::string::npos);
  }
  EXPECT_THROW(CartesianSegment(at(0, 0, 0), at(NAN, 0, 0), CartesianLimits()),
               std::invalid_argument);
  // A trajectory longer than Ruckig's numerical limit: its error code comes back.
  try {
    CartesianSegment(at(0, 0, 0), at(1e9, 0, 0), CartesianLimits());
    FAIL() << "no exception";
  } catch (const rope_mpc::MotionError& error) {
    EXPECT_EQ(error.code, -101) << error.what();
    EXPECT_NE(std::string(error.what()).find("result code -101"), std::string::npos);
  }
  EXPECT_THROW(rope_mpc::sampleMotion({at(0, 0, 0)}, CartesianLimits(), 0.01),
               std::invalid_argument);
}
