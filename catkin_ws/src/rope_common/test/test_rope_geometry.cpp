// Tests of rope_common/rope_geometry.h against hand-computed cases.
#include <cmath>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>

#include "rope_common/rope_geometry.h"

namespace rope_common {
namespace {

TEST(PolylineTest, LengthOfAnLShape) {
  Polyline l(3, 2);
  l << 0, 0, 3, 0, 3, 4;
  EXPECT_DOUBLE_EQ(polylineLength(l), 7.0);
}

TEST(PolylineTest, ResampleIsEquidistantAndKeepsEnds) {
  Polyline l(3, 2);
  l << 0, 0, 3, 0, 3, 4;
  const Polyline r = resamplePolyline(l, 8);  // spacing 1
  ASSERT_EQ(r.rows(), 8);
  EXPECT_TRUE(r.row(0).isApprox(l.row(0)));
  EXPECT_TRUE(r.row(7).isApprox(l.row(2)));
  EXPECT_NEAR(r(3, 0), 3.0, 1e-12);  // the corner is at arc length 3
  EXPECT_NEAR(r(3, 1), 0.0, 1e-12);
  EXPECT_NEAR(r(5, 1), 2.0, 1e-12);
  for (int i = 1; i < 8; ++i) {
    const double d = (r.row(i) - r.row(i - 1)).norm();
    // Chords across the corner are shorter than the arc; elsewhere exactly 1.
    if (i != 3 && i != 4) {
      EXPECT_NEAR(d, 1.0, 1e-12) << i;
    }
  }
}

TEST(PolylineTest, ResampleToStateOf3DPolylineUsesArcLengthIn3D) {
  Polyline p(2, 3);
  p << 0, 0, 0, 0.64, 0, 0.48;  // length 0.8, planar projection 0.64
  const RopePoints s = resampleToState(p);
  EXPECT_NEAR(s(32, 0), 0.32, 1e-12);
  EXPECT_NEAR(s(64, 0), 0.64, 1e-12);
}

TEST(PolylineTest, RejectsDegenerateInput) {
  EXPECT_THROW(resamplePolyline(Polyline::Zero(1, 2), 5), std::invalid_argument);
  EXPECT_THROW(resamplePolyline(Polyline::Zero(3, 2), 5), std::invalid_argument);
  Polyline ok(2, 2);
  ok << 0, 0, 1, 0;
  EXPECT_THROW(resamplePolyline(ok, 1), std::invalid_argument);
  ok(1, 1) = NAN;
  EXPECT_THROW(resamplePolyline(ok, 5), std::invalid_argument);
}

TEST(BSplineTest, ClampedSplineInterpolatesEndsAndReproducesALine) {
  Polyline control(6, 2);
  for (int i = 0; i < 6; ++i) control.row(i) << i, 2.0 * i;  // collinear, evenly spaced
  const Polyline curve = clampedCubicBSpline(control, 101);
  EXPECT_TRUE(curve.row(0).isApprox(control.row(0)));
  EXPECT_TRUE(curve.row(100).isApprox(control.row(5)));
  for (int s = 0; s < 101; ++s) EXPECT_NEAR(curve(s, 1), 2.0 * curve(s, 0), 1e-12);
}

TEST(BSplineTest, MatchesTheBernsteinFormForFourControlPoints) {
  // With 4 control points a clamped cubic b-spline is the cubic Bezier curve.
  Polyline control(4, 2);
  control << 0, 0, 1, 2, 3, 2, 4, 0;
  const Polyline curve = clampedCubicBSpline(control, 11);
  for (int s = 0; s <= 10; ++s) {
    const double t = s / 10.0, m = 1.0 - t;
    const Eigen::RowVector2d expected = m * m * m * control.row(0) +
                                        3 * m * m * t * control.row(1) +
                                        3 * m * t * t * control.row(2) + t * t * t * control.row(3);
    EXPECT_TRUE(curve.row(s).isApprox(expected, 1e-12)) << s;
  }
}

TEST(RandomRopeTest, HasTheLengthFitsTheWorkspaceAndIsSeeded) {
  RandomRopeParams params;
  params.length_m = 1.25;
  params.workspace_m = 1.0;
  std::mt19937_64 rng(7);
  for (int k = 0; k < 50; ++k) {
    const Polyline rope = randomBSplineRope(rng, params);
    EXPECT_NEAR(polylineLength(rope), 1.25, 1e-9);
    EXPECT_LE(rope.cwiseAbs().maxCoeff(), 0.5 - params.margin_m + 1e-12);
  }
  std::mt19937_64 a(3), b(3);
  EXPECT_EQ(randomBSplineRope(a, params), randomBSplineRope(b, params));
}

TEST(RandomRopeTest, ImpossibleRopeThrows) {
  RandomRopeParams params;
  params.length_m = 100.0;
  params.max_attempts = 20;
  std::mt19937_64 rng(1);
  EXPECT_THROW(randomBSplineRope(rng, params), std::runtime_error);
}

TEST(RandomRopeTest, GivesTheControlPointsOfTheCurveItReturns) {
  RandomRopeParams params;
  std::mt19937_64 a(11), b(11);
  Polyline control;
  const Polyline rope = randomBSplineRope(a, params, &control);
  EXPECT_EQ(rope, randomBSplineRope(b, params));  // asking for them changes nothing
  ASSERT_EQ(control.rows(), params.control_points);
  EXPECT_TRUE(clampedCubicBSpline(control, static_cast<int>(rope.rows())).isApprox(rope, 1e-12));
}

TEST(PerturbedRopeTest, StaysNearTheStartHasTheLengthAndFits) {
  RandomRopeParams params;
  std::mt19937_64 start_rng(5);
  Polyline control;
  const RopePoints start = resampleToState(randomBSplineRope(start_rng, params, &control));
  std::mt19937_64 same(9);
  EXPECT_TRUE(
      resampleToState(perturbedBSplineRope(same, params, control, 0.0)).isApprox(start, 1e-9));
  double previous = 0.0;
  for (const double radius : {0.05, 0.15, 0.4}) {
    double total = 0.0;
    for (int k = 0; k < 30; ++k) {
      std::mt19937_64 rng(100 + k);
      const Polyline rope = perturbedBSplineRope(rng, params, control, radius);
      EXPECT_NEAR(polylineLength(rope), params.length_m, 1e-9);
      EXPECT_LE(rope.cwiseAbs().maxCoeff(), 0.5 - params.margin_m + 1e-9);
      total += averageDeviation(resampleToState(rope), start);
    }
    const double mean = total / 30;
    EXPECT_GT(mean, previous) << radius;  // farther for a larger radius
    EXPECT_LT(mean, radius) << radius;    // the curve moves less than its control points
    previous = mean;
  }
  std::mt19937_64 a(3), b(3);
  EXPECT_EQ(perturbedBSplineRope(a, params, control, 0.1),
            perturbedBSplineRope(b, params, control, 0.1));
}

TEST(PerturbedRopeTest, BadInputThrows) {
  RandomRopeParams params;
  std::mt19937_64 rng(1);
  EXPECT_THROW(perturbedBSplineRope(rng, params, Polyline::Zero(3, 2), 0.1), std::invalid_argument);
  EXPECT_THROW(perturbedBSplineRope(rng, params, Polyline::Random(6, 2), -0.1),
               std::invalid_argument);
}

TEST(DeviationTest, AverageAndMaximum) {
  RopePoints a = RopePoints::Zero(), b = RopePoints::Zero();
  b(0, 0) = 0.65;  // one point 0.65 m off
  EXPECT_NEAR(averageDeviation(a, b), 0.01, 1e-12);
  EXPECT_NEAR(maximumDeviation(a, b), 0.65, 1e-12);
}

}  // namespace
}  // namespace rope_common
