// Tests of panda_bullet_sim/rope_mechanics.h: the bending energy and its forces, the implicit
// step, Coulomb friction.
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "panda_bullet_sim/rope_mechanics.h"

namespace panda_bullet_sim {
namespace {

NodeMatrix randomChain(std::mt19937_64& rng, int n, double segment, double max_turn_rad) {
  std::uniform_real_distribution<double> turn(-max_turn_rad, max_turn_rad), lift(-0.3, 0.3);
  NodeMatrix x(n, 3);
  x.row(0).setZero();
  double heading = 0.0, pitch = 0.0;
  for (int i = 1; i < n; ++i) {
    heading += turn(rng);
    pitch = 0.5 * pitch + lift(rng);
    x.row(i) = x.row(i - 1) + segment * Eigen::RowVector3d(std::cos(heading) * std::cos(pitch),
                                                           std::sin(heading) * std::cos(pitch),
                                                           std::sin(pitch));
  }
  return x;
}

TEST(RopeMechanicsTest, ForcesAreTheEnergysNegativeGradient) {
  std::mt19937_64 rng(3);
  const double ei = 1.5e-3, l = 0.02;
  const NodeMatrix x = randomChain(rng, 12, l, 1.0);
  const NodeMatrix f = bendingForces(x, ei, l);
  const double h = 1e-7;
  for (int i = 0; i < x.rows(); ++i)
    for (int c = 0; c < 3; ++c) {
      NodeMatrix plus = x, minus = x;
      plus(i, c) += h;
      minus(i, c) -= h;
      const double numeric = -(bendingEnergy(plus, ei, l) - bendingEnergy(minus, ei, l)) / (2 * h);
      EXPECT_NEAR(f(i, c), numeric, 1e-6 * (1.0 + std::abs(numeric))) << i << " " << c;
    }
}

TEST(RopeMechanicsTest, EnergyIsTheContinuumOneForAnArc) {
  // An arc of radius R: EI / (2 R^2) per metre of rope, up to the discretisation.
  const int n = 65;
  const double radius = 0.2, l = 0.01, ei = 2e-3;
  NodeMatrix x(n, 3);
  for (int i = 0; i < n; ++i) {
    const double t = i * l / radius;
    x.row(i) << radius * std::sin(t), radius * (1 - std::cos(t)), 0.0;
  }
  const double chord = 2 * radius * std::sin(l / (2 * radius));  // segment length of the arc
  const double expected = ei / (2 * radius * radius) * (n - 2) * l;
  EXPECT_NEAR(bendingEnergy(x, ei, chord), expected, 0.01 * expected);
  // Interior forces of a uniform arc point nowhere in the plane but at the ends.
  const NodeMatrix f = bendingForces(x, ei, chord);
  EXPECT_LT(f.middleRows(3, n - 6).norm(), 1e-6 * f.norm());
}

TEST(RopeMechanicsTest, StraightChainFeelsNothingAndForcesCancel) {
  std::mt19937_64 rng(4);
  NodeMatrix straight(10, 3);
  for (int i = 0; i < 10; ++i) straight.row(i) << 0.02 * i, 0.01 * i, 0.0;
  EXPECT_LT(bendingForces(straight, 1e-3, 0.02).norm(), 1e-12);
  const NodeMatrix bent = randomChain(rng, 10, 0.02, 0.8);
  const NodeMatrix f = bendingForces(bent, 1e-3, 0.02);
  EXPECT_LT(f.colwise().sum().norm(), 1e-9 * f.norm());  // no net force
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();
  for (int i = 0; i < 10; ++i) torque += bent.row(i).transpose().cross(f.row(i).transpose());
  EXPECT_LT(torque.norm(), 1e-9 * f.norm());  // nor a net torque
  EXPECT_NEAR(turningAngles(straight).maxCoeff(), 0.0, 1e-7);
}

TEST(RopeMechanicsTest, ImplicitStepRelaxesAKinkWithoutBlowingUp) {
  // A 67-degree kink, stepped at 5 ms (past the explicit limit of about 0.9 ms) with the segment
  // lengths projected back after each step as Bullet's links do: the kink unbends, nothing
  // explodes.
  const int n = 21;
  const double l = 0.015, mass = 1.5e-3, ei = 1.5e-3, h = 0.005;
  NodeMatrix x(n, 3), v = NodeMatrix::Zero(n, 3);
  for (int i = 0; i < n; ++i) x.row(i) << l * i, (i == n / 2 ? 0.01 : 0.0), 0.0;
  const BendingStep step(Eigen::VectorXd::Constant(n, mass), ei, l, h);
  const double start = turningAngles(x).maxCoeff();
  for (int k = 0; k < 200; ++k) {
    v += step.velocityChange(x, v);
    const NodeMatrix before = x;
    x += h * v;
    for (int iteration = 0; iteration < 8; ++iteration)
      for (int i = 0; i + 1 < n; ++i) {
        const Eigen::RowVector3d d = x.row(i + 1) - x.row(i);
        const Eigen::RowVector3d correction = 0.5 * (d.norm() - l) * d.normalized();
        x.row(i) += correction;
        x.row(i + 1) -= correction;
      }
    v = (x - before) / h;
    ASSERT_TRUE(x.allFinite());
  }
  EXPECT_LT(turningAngles(x).maxCoeff(), 0.05 * start);
  EXPECT_LT(v.norm(), 0.2);
}

TEST(RopeMechanicsTest, ImplicitSolveMatchesADenseOne) {
  // The step's banded solve against a dense one of the same system, at h = 0: dv = h F / m.
  std::mt19937_64 rng(5);
  const int n = 9;
  const double l = 0.02, mass = 2e-3, ei = 1e-3, h = 1e-7;
  const NodeMatrix x = randomChain(rng, n, l, 0.6);
  const BendingStep step(Eigen::VectorXd::Constant(n, mass), ei, l, h);
  const NodeMatrix dv = step.velocityChange(x, NodeMatrix::Zero(n, 3));
  const NodeMatrix expected = h * bendingForces(x, ei, l) / mass;
  EXPECT_LT((dv - expected).norm(), 1e-6 * expected.norm());
  EXPECT_NEAR(lumpedNodeMasses(5, 0.1, 2.0).sum(), 0.2, 1e-12);
  EXPECT_NEAR(lumpedNodeMasses(5, 0.1, 2.0)(0), 0.025, 1e-12);
}

TEST(RopeMechanicsTest, CoulombFrictionSticksThenSlides) {
  const double mu = 0.4, g = 9.81, h = 0.002;
  const double removed = mu * g * h;
  EXPECT_EQ(coulombFriction({0.5 * removed, 0.0}, mu, g, h), Eigen::Vector2d::Zero());
  const Eigen::Vector2d fast = coulombFriction({0.0, 1.0}, mu, g, h);
  EXPECT_NEAR(fast.y(), 1.0 - removed, 1e-12);
  EXPECT_NEAR(fast.x(), 0.0, 1e-12);
  EXPECT_EQ(coulombFriction({0.0, 1.0}, 0.0, g, h), Eigen::Vector2d(0.0, 1.0));
  EXPECT_EQ(coulombFriction({0.0, 1.0}, mu, -3.0, h), Eigen::Vector2d(0.0, 1.0));  // lifted off
}

}  // namespace
}  // namespace panda_bullet_sim
