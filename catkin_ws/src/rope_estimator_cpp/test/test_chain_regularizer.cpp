// Tests of rope_estimator_cpp/chain_regularizer.h: zero where it should be, finite differences.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "rope_estimator_cpp/chain_regularizer.h"

namespace rope_estimator_cpp {
namespace {

/// The regulariser's gradient at `p` against central finite differences.
void expectGradientMatchesFiniteDifferences(const ChainRegularizer& r, const PixelPoints& p) {
  PixelPoints g = PixelPoints::Zero(p.rows(), 2);
  r.evaluate(p, &g);
  const double h = 1e-6;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    for (int c = 0; c < 2; ++c) {
      PixelPoints plus = p, minus = p, unused = PixelPoints::Zero(p.rows(), 2);
      plus(i, c) += h;
      minus(i, c) -= h;
      const double numeric = (r.evaluate(plus, &unused) - r.evaluate(minus, &unused)) / (2 * h);
      EXPECT_NEAR(g(i, c), numeric, 1e-5 * std::max(1.0, std::abs(numeric))) << i << "," << c;
    }
  }
}

TEST(ChainRegularizerTest, ZeroForAnEvenGentleChain) {
  PixelPoints p(10, 2);
  for (int i = 0; i < 10; ++i) p.row(i) << 3.0 * i, 0.0;
  const ChainRegularizer r;
  PixelPoints g = PixelPoints::Zero(10, 2);
  EXPECT_NEAR(r.evaluate(p, &g), 0.0, 1e-12);
  EXPECT_NEAR(g.norm(), 0.0, 1e-12);
}

TEST(ChainRegularizerTest, PenalisesStretchAndSharpBendsWithTheRightGradient) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> jitter(-2.0, 2.0);
  PixelPoints p(12, 2);
  for (int i = 0; i < 12; ++i) p.row(i) << 3.0 * i + jitter(rng), jitter(rng);
  const ChainRegularizer r;
  PixelPoints g = PixelPoints::Zero(12, 2);
  const double value = r.evaluate(p, &g);
  EXPECT_GT(value, 0.0);
  expectGradientMatchesFiniteDifferences(r, p);
  PixelPoints same = PixelPoints::Zero(4, 2), unused = PixelPoints::Zero(4, 2);
  EXPECT_THROW(r.evaluate(same, &unused), std::invalid_argument);
}

TEST(ChainRegularizerTest, AKnownRopeLengthPenalisesAChainOfAnotherLength) {
  PixelPoints p(10, 2);
  for (int i = 0; i < 10; ++i) p.row(i) << 3.0 * i, 0.0;  // 27 px, even and straight
  ChainRegularizerOptions options;
  options.rope_length_px = 27.0;
  PixelPoints g = PixelPoints::Zero(10, 2);
  EXPECT_NEAR(ChainRegularizer(options).evaluate(p, &g), 0.0, 1e-12);
  EXPECT_NEAR(g.norm(), 0.0, 1e-12);
  options.rope_length_px = 27.0 / 1.1;  // the chain is 10 % too long
  g.setZero();
  const double value = ChainRegularizer(options).evaluate(p, &g);
  EXPECT_NEAR(value, options.rope_length_weight * 0.01, 1e-9 * options.rope_length_weight);
  // Descent (-g) moves the two ends inward, shortening the chain, and the middle not at all.
  EXPECT_LT(g(0, 0), 0.0);
  EXPECT_GT(g(9, 0), 0.0);
  EXPECT_NEAR(g.middleRows(1, 8).norm(), 0.0, 1e-9);
  // Finite differences on a jittered chain with every term active.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> jitter(-2.0, 2.0);
  for (int i = 0; i < 10; ++i) p.row(i) << 3.0 * i + jitter(rng), jitter(rng);
  expectGradientMatchesFiniteDifferences(ChainRegularizer(options), p);
}

TEST(ChainRegularizerTest, TheSmoothnessTermPaysForEveryTurn) {
  // Three points turning by 30 degrees: far below the bend bound, so only the elastic term pays,
  // smooth_weight * (1 - cos 30 degrees), and a straight chain pays nothing.
  PixelPoints p(3, 2);
  p << 0.0, 0.0, 4.0, 0.0, 4.0 + 4.0 * std::cos(M_PI / 6), 4.0 * std::sin(M_PI / 6);
  ChainRegularizerOptions options;
  options.smooth_weight = 50.0;
  PixelPoints g = PixelPoints::Zero(3, 2);
  EXPECT_NEAR(ChainRegularizer(options).evaluate(p, &g), 50.0 * (1.0 - std::cos(M_PI / 6)), 1e-9);
  EXPECT_NEAR(ChainRegularizer().evaluate(p, &g), 0.0, 1e-12);
  // Descent straightens it: the middle point moves toward the line between its neighbours (+y).
  g.setZero();
  ChainRegularizer(options).evaluate(p, &g);
  EXPECT_LT(g(1, 1), 0.0);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> jitter(-2.0, 2.0);
  PixelPoints q(12, 2);
  for (int i = 0; i < 12; ++i) q.row(i) << 3.0 * i + jitter(rng), jitter(rng);
  expectGradientMatchesFiniteDifferences(ChainRegularizer(options), q);
}

TEST(ChainRegularizerTest, TheWiggleTermPaysForAZigzagNotForAnArc) {
  PixelPoints arc(12, 2), zigzag(12, 2);
  for (int i = 0; i < 12; ++i) {
    arc.row(i) << 40.0 * std::cos(0.08 * i), 40.0 * std::sin(0.08 * i);  // constant turns
    zigzag.row(i) << 3.0 * i, (i % 2) * 1.0;
  }
  ChainRegularizerOptions options;
  options.wiggle_weight = 10.0;
  const ChainRegularizer wiggle(options), plain;
  PixelPoints g = PixelPoints::Zero(12, 2), h = PixelPoints::Zero(12, 2);
  EXPECT_NEAR(wiggle.evaluate(arc, &g), plain.evaluate(arc, &h), 1e-9);
  EXPECT_NEAR((g - h).norm(), 0.0, 1e-9);
  // The zigzag turns by +-2 atan(1/3) at its joints: 9 changes of 4 atan(1/3) each.
  const double change = 4.0 * std::atan(1.0 / 3.0);
  EXPECT_NEAR(wiggle.evaluate(zigzag, &g) - plain.evaluate(zigzag, &h), 9 * 10.0 * change * change,
              1e-9);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> jitter(-2.0, 2.0);
  PixelPoints q(12, 2);
  for (int i = 0; i < 12; ++i) q.row(i) << 3.0 * i + jitter(rng), jitter(rng);
  expectGradientMatchesFiniteDifferences(wiggle, q);
}

}  // namespace
}  // namespace rope_estimator_cpp
