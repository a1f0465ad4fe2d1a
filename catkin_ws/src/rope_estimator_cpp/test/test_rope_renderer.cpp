// Tests of rope_estimator_cpp/rope_renderer.h: values at known distances, gradient against
// finite differences.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "rope_estimator_cpp/rope_renderer.h"

namespace rope_estimator_cpp {
namespace {

double pAt(const RopeRender& r, int u, int v) {
  for (std::size_t k = 0; k < r.pixel.size(); ++k)
    if (r.pixel[k] == v * r.width + u) return r.p[k];
  return 0.0;
}

TEST(RopeRendererTest, ValuesAtKnownDistances) {
  const RopeRenderer renderer(2.0, 4.0);
  PixelPoints line(3, 2);
  line << 10, 20, 30, 20, 30, 40;  // an L: along v = 20, then down u = 30
  const RopeRender r = renderer.render(line, 64, 64);
  EXPECT_NEAR(pAt(r, 15, 20), 1.0, 1e-12);                   // on the first segment
  EXPECT_NEAR(pAt(r, 15, 22), std::exp(-4.0 / 4.0), 1e-12);  // 2 px = one sigma away
  EXPECT_NEAR(pAt(r, 7, 20), std::exp(-9.0 / 4.0), 1e-12);   // 3 px beyond the end point
  EXPECT_NEAR(pAt(r, 33, 30), std::exp(-9.0 / 4.0), 1e-12);  // beside the second segment
  EXPECT_EQ(pAt(r, 15, 29), 0.0);                            // 9 px away: outside the 8 px band
  for (std::size_t k = 0; k < r.pixel.size(); ++k) {
    const int v = r.pixel[k] / r.width;
    if (r.pixel[k] % r.width < 27 && v == 20) EXPECT_EQ(r.segment[k], 0);
    if (v > 24 && r.pixel[k] % r.width > 26) EXPECT_EQ(r.segment[k], 1);
  }
}

TEST(RopeRendererTest, BackwardMatchesFiniteDifferences) {
  const RopeRenderer renderer(2.5);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> jitter(-3.0, 3.0), weight(-1.0, 1.0);
  PixelPoints points(9, 2);
  for (int i = 0; i < 9; ++i)
    points.row(i) << 20 + 5 * i + jitter(rng), 40 + 6 * std::sin(i) + jitter(rng);
  const RopeRender base = renderer.render(points, 96, 96);
  // f(points) = sum_k g_k P_k with fixed random g_k (on the pixels of the band).
  std::vector<double> g(base.pixel.size());
  for (double& x : g) x = weight(rng);
  PixelPoints analytic = PixelPoints::Zero(9, 2);
  renderer.backward(base, points, g, &analytic);
  auto f = [&](const PixelPoints& q) {
    const RopeRender r = renderer.render(q, 96, 96);
    double sum = 0.0;
    for (std::size_t k = 0; k < base.pixel.size(); ++k)
      sum += g[k] * pAt(r, base.pixel[k] % 96, base.pixel[k] / 96);
    return sum;
  };
  const double h = 1e-5;
  for (int i = 0; i < 9; ++i) {
    for (int c = 0; c < 2; ++c) {
      PixelPoints plus = points, minus = points;
      plus(i, c) += h;
      minus(i, c) -= h;
      const double numeric = (f(plus) - f(minus)) / (2 * h);
      EXPECT_NEAR(analytic(i, c), numeric, 1e-4 * std::max(1.0, std::abs(numeric)))
          << i << "," << c;
    }
  }
}

TEST(RopeRendererTest, RejectsBadInput) {
  const RopeRenderer renderer(2.0);
  EXPECT_THROW(renderer.render(PixelPoints::Zero(1, 2), 10, 10), std::invalid_argument);
  PixelPoints bad(2, 2);
  bad << 0, 0, NAN, 1;
  EXPECT_THROW(renderer.render(bad, 10, 10), std::invalid_argument);
  EXPECT_THROW(RopeRenderer(0.0), std::invalid_argument);
  PixelPoints far(2, 2);
  far << 500, 500, 600, 600;
  EXPECT_TRUE(renderer.render(far, 64, 64).pixel.empty());
}

}  // namespace
}  // namespace rope_estimator_cpp
