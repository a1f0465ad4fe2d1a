// The simulated rope against physics (RopeWorld with its default parameters): a cantilever droops
// as the heavy elastica does, a straight rope stays straight, a U-bend on a frictionless table
// opens, and random drags leave the rope smooth and its length unchanged.
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "panda_bullet_sim/rope_mechanics.h"
#include "panda_bullet_sim/rope_world.h"

namespace panda_bullet_sim {
namespace {

constexpr double kGravity = 9.81;

/// Tip deflection (m, downwards) of a heavy elastica: a rope of length `length_m`, weight per
/// metre `w` (N/m) and stiffness `ei` (N m^2) clamped horizontally at s = 0. The angle theta(s)
/// below the horizontal solves EI theta'' = -w (L - s) cos(theta), theta(0) = 0, theta'(L) = 0
/// (no moment at the free tip): shooting on theta'(0), RK4, bisection.
double elasticaTipDeflection(double length_m, double w, double ei) {
  const int steps = 2000;
  const double ds = length_m / steps;
  // Integrates from the clamp with theta'(0) = k0; returns theta'(L), and the deflection.
  auto shoot = [&](double k0, double* deflection) {
    double theta = 0.0, kappa = k0, y = 0.0;
    auto rhs = [&](double s, double t) { return -w / ei * (length_m - s) * std::cos(t); };
    for (int i = 0; i < steps; ++i) {
      const double s = i * ds;
      const double t1 = theta, k1 = kappa;
      const double a1 = rhs(s, t1);
      const double t2 = theta + 0.5 * ds * k1, k2 = kappa + 0.5 * ds * a1;
      const double a2 = rhs(s + 0.5 * ds, t2);
      const double t3 = theta + 0.5 * ds * k2, k3 = kappa + 0.5 * ds * a2;
      const double a3 = rhs(s + 0.5 * ds, t3);
      const double t4 = theta + ds * k3, k4 = kappa + ds * a3;
      const double a4 = rhs(s + ds, t4);
      y += ds / 6.0 * (std::sin(t1) + 2 * std::sin(t2) + 2 * std::sin(t3) + std::sin(t4));
      theta += ds / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
      kappa += ds / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4);
    }
    if (deflection) *deflection = y;
    return kappa;
  };
  // The clamp's curvature lies between 0 (theta'(L) > 0) and the linear theory's w L^2 / (2 EI)
  // (more than the moment a drooping rope needs, theta'(L) < 0).
  double low = 0.0, high = w * length_m * length_m / (2 * ei);
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (low + high);
    (shoot(mid, nullptr) > 0.0 ? high : low) = mid;
  }
  double deflection = 0.0;
  shoot(0.5 * (low + high), &deflection);
  return deflection;
}

NodeMatrix withZ(const rope_common::RopePoints& points) {
  NodeMatrix x = NodeMatrix::Zero(points.rows(), 3);
  x.leftCols(2) = points;
  return x;
}

/// Share of the state's turning angles above 45 degrees.
double kinkShare(const rope_common::RopePoints& points) {
  const Eigen::VectorXd angles = turningAngles(withZ(points));
  return static_cast<double>((angles.array() > M_PI / 4).count()) / angles.size();
}

TEST(RopePhysicsTest, ElasticaSolverAgreesWithLinearTheoryForSmallLoads) {
  // wL^3 / EI = 0.1: the tip deflection is w L^4 / (8 EI) to within a percent.
  const double w = 1.0, ei = 1.0, length = std::cbrt(0.1);
  const double linear = w * std::pow(length, 4) / (8 * ei);
  EXPECT_NEAR(elasticaTipDeflection(length, w, ei), linear, 0.01 * linear);
}

TEST(RopePhysicsTest, CantileverDroopsLikeTheHeavyElastica) {
  RopeParams params;
  params.length_m = 0.6;      // short enough to lie on the table with its clamp at the edge
  params.table_size_m = 0.5;  // the table's edge at x = 0.25 m, inside the workspace
  const double segment = params.length_m / (params.num_nodes - 1);
  const double w = params.linear_density_kg_per_m * kGravity;
  const double edge = params.table_size_m / 2.0;
  for (const int free_segments : {10, 16, 24}) {
    RopeWorld world(params);
    const int last_on_table = params.num_nodes - 1 - free_segments;
    const double x_clamp = edge - 0.001;  // the last clamped node just inside the edge
    rope_common::Polyline straight(2, 2);
    straight << x_clamp - last_on_table * segment, 0.0, x_clamp + free_segments * segment, 0.0;
    world.reset(straight, false);
    world.clamp(0, last_on_table);
    for (int k = 0; k < static_cast<int>(6.0 / params.time_step_s); ++k) world.step();
    const rope_common::Polyline nodes = world.nodePositions();
    const double simulated = nodes(last_on_table, 2) - nodes(params.num_nodes - 1, 2);
    // The hinge at the last clamped node bends over half a segment on either side of it (its
    // Voronoi length), so the free rope starts half a segment before that node: the continuum
    // rope it stands for is clamped there.
    const double overhang = (free_segments + 0.5) * segment;
    const double expected = elasticaTipDeflection(overhang, w, params.bending_stiffness_nm2);
    EXPECT_NEAR(simulated, expected, 0.1 * expected)
        << "overhang " << overhang << " m: tip " << simulated << " m down, elastica " << expected;
    std::printf(
        "cantilever: overhang %.4f m, tip %.2f mm down, heavy elastica %.2f mm (%+.1f %%)\n",
        overhang, 1000 * simulated, 1000 * expected, 100 * (simulated / expected - 1));
    EXPECT_LT(world.maxNodeSpeed(), params.settle_speed_mps)
        << "still moving, overhang " << overhang;
    EXPECT_NEAR(world.currentLength(), params.length_m, 0.02 * params.length_m);
  }
}

TEST(RopePhysicsTest, StraightRopeAtRestStaysStraight) {
  const RopeParams params;
  RopeWorld world(params);
  rope_common::Polyline line(2, 2);
  line << -0.3, -0.35, 0.3, 0.45;
  world.reset(line);
  const rope_common::Polyline start = world.nodePositions();
  for (int k = 0; k < static_cast<int>(3.0 / params.time_step_s); ++k) world.step();
  EXPECT_LT(turningAngles(world.nodePositions()).maxCoeff(), 0.5 * M_PI / 180);
  EXPECT_LT((world.nodePositions() - start).rowwise().norm().maxCoeff(), 0.001);
  EXPECT_NEAR(world.currentLength(), params.length_m, 0.005 * params.length_m);
}

TEST(RopePhysicsTest, UBendOnAFrictionlessTableOpensMonotonically) {
  RopeParams params;
  params.friction_coefficient = 0.0;
  RopeWorld world(params);
  // Two straight legs joined by a half circle of radius 6 cm, 1 m in all.
  const double r = 0.06, leg = (params.length_m - M_PI * r) / 2;
  std::vector<Eigen::Vector2d> points;
  for (int i = 0; i <= 40; ++i) points.emplace_back(0.2 - leg + leg * i / 40.0, -r);
  for (int i = 1; i < 40; ++i) {
    const double t = -M_PI / 2 + M_PI * i / 40.0;
    points.emplace_back(0.2 + r * std::cos(t), r * std::sin(t));
  }
  for (int i = 0; i <= 40; ++i) points.emplace_back(0.2 - leg * i / 40.0, r);
  rope_common::Polyline u(points.size(), 2);
  for (std::size_t i = 0; i < points.size(); ++i) u.row(i) = points[i].transpose();
  world.reset(u, false);
  auto opening = [&] {  // end to end, m
    const rope_common::Polyline x = world.nodePositions();
    return (x.row(0) - x.row(x.rows() - 1)).norm();
  };
  // It opens: its bending energy falls at every step (to within 0.1 % of the start, contact
  // noise; the energy the rope had is spent, not swapped back and forth with its motion) until
  // nearly all of it (98 %) is gone, and then it
  // lies nearly straight. (The ends themselves first come closer: the bend pushes the legs apart
  // near it, and each leg turns about its middle.)
  const double segment = params.length_m / (params.num_nodes - 1);
  auto energy = [&] {
    return bendingEnergy(world.nodePositions(), params.bending_stiffness_nm2, segment);
  };
  const double start = energy();
  double previous = start, t = 0.0;
  for (; previous > 0.02 * start && t < 20.0; t += params.time_step_s) {
    world.step();
    const double now = energy();
    ASSERT_LE(now, previous + 1e-3 * start)
        << "the bending energy rose at " << t << " s, to " << now << " J";
    previous = now;
  }
  EXPECT_LE(previous, 0.02 * start) << "after " << t << " s";
  EXPECT_GT(opening(), 0.9 * params.length_m) << "after " << t << " s";
  std::printf("U-bend: 98 %% of its bending energy gone after %.2f s, ends %.3f m apart\n", t,
              opening());
  EXPECT_NEAR(world.currentLength(), params.length_m, 0.02 * params.length_m);
}

TEST(RopePhysicsTest, SixtyRandomDragsLeaveTheRopeSmooth) {
  // The generator's actions (1-3 cm, any node, any direction) on fresh random ropes.
  const RopeParams params;
  for (const unsigned seed : {11u, 12u, 13u, 14u}) {
    RopeWorld world(params);
    std::mt19937_64 rng(seed);
    world.resetRandom(rng);
    std::uniform_int_distribution<int> node(0, 64);
    std::uniform_real_distribution<double> length(0.01, 0.03), angle(-M_PI, M_PI);
    for (int done = 0; done < 60;) {
      const int i = node(rng);
      const double l = length(rng), t = angle(rng);
      const Eigen::Vector2d d(l * std::cos(t), l * std::sin(t));
      if (((world.state().row(i).transpose() + d).cwiseAbs().array() > params.workspace_m / 2)
              .any())
        continue;
      ASSERT_NO_THROW(world.applyAction(i, d)) << "seed " << seed << " action " << done;
      ++done;
      ASSERT_NEAR(world.currentLength(), params.length_m, 0.02 * params.length_m)
          << "seed " << seed << " action " << done;
    }
    EXPECT_LE(kinkShare(world.state()), 0.05) << "seed " << seed;
  }
}

}  // namespace
}  // namespace panda_bullet_sim
