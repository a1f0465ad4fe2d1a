// Tests of rope_estimator_cpp/scaled_refiner.h: the pyramid's point mapping, the width
// measurement, and refinement of wide ropes, of two parallel ropes and of a crossing.
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "rope_common/rope_geometry.h"
#include "rope_estimator_cpp/scaled_refiner.h"
#include "synthetic_rope.h"

namespace rope_estimator_cpp {
namespace {

double median(Eigen::VectorXd v) {
  std::sort(v.data(), v.data() + v.size());
  return v[v.size() / 2];
}

// `line` drawn `thickness` px wide into `image` (anti-aliased, sub-pixel).
void draw(cv::Mat* image, const PixelPoints& line, const cv::Scalar& rgb, int thickness) {
  for (Eigen::Index i = 1; i < line.rows(); ++i)
    cv::line(
        *image,
        cv::Point(static_cast<int>(line(i - 1, 0) * 16), static_cast<int>(line(i - 1, 1) * 16)),
        cv::Point(static_cast<int>(line(i, 0) * 16), static_cast<int>(line(i, 1) * 16)), rgb,
        thickness, cv::LINE_AA, 4);
}

// A gentle curve across a width x height image, 65 points equally spaced.
PixelPoints curve(int width, int height, double offset_px = 0.0) {
  PixelPoints dense(400, 2);
  for (int i = 0; i < 400; ++i) {
    const double s = i / 399.0;
    dense.row(i) << 0.12 * width + 0.76 * width * s,
        0.5 * height + 0.18 * height * std::sin(1.6 * M_PI * s) + offset_px;
  }
  return rope_common::resamplePolyline(rope_common::Polyline(dense), 65);
}

// What a person clicking along the rope gives: 5 points at equal steps, ends included, each moved
// by seeded noise of noise_px RMS.
PixelPoints clicked(const PixelPoints& truth, double noise_px, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px / std::sqrt(2.0));
  PixelPoints five = rope_common::resamplePolyline(rope_common::Polyline(truth), 5);
  for (Eigen::Index i = 0; i < five.rows(); ++i)
    five.row(i) += Eigen::RowVector2d(noise(rng), noise(rng));
  return five;
}

PixelPoints chord65(const PixelPoints& points) {
  return rope_common::resamplePolyline(rope_common::Polyline(points), 65);
}

TEST(ScaledRefinerTest, PyramidLevelsMapPointsExactly) {
  // A Gaussian spot at a sub-pixel place; pyrDown twice; its centroid on level 2 is where
  // toLevel puts the place, and fromLevel inverts toLevel.
  const double x0 = 101.3, y0 = 77.6, s = 6.0;
  cv::Mat image(200, 256, CV_32FC1);
  for (int r = 0; r < image.rows; ++r)
    for (int c = 0; c < image.cols; ++c)
      image.at<float>(r, c) =
          static_cast<float>(std::exp(-((c - x0) * (c - x0) + (r - y0) * (r - y0)) / (2 * s * s)));
  cv::Mat level = image;
  for (int k = 0; k < 2; ++k) {
    cv::Mat half;
    cv::pyrDown(level, half);
    level = half;
  }
  double sum = 0, sx = 0, sy = 0;
  for (int r = 0; r < level.rows; ++r)
    for (int c = 0; c < level.cols; ++c) {
      sum += level.at<float>(r, c);
      sx += c * level.at<float>(r, c);
      sy += r * level.at<float>(r, c);
    }
  PixelPoints p(1, 2);
  p << x0, y0;
  const PixelPoints on2 = toLevel(p, 2);
  EXPECT_NEAR(sx / sum, on2(0, 0), 0.01);
  EXPECT_NEAR(sy / sum, on2(0, 1), 0.01);
  EXPECT_NEAR((fromLevel(on2, 2) - p).norm(), 0.0, 1e-12);
  EXPECT_NEAR((fromLevel(toLevel(curve(640, 480), 3), 3) - curve(640, 480)).norm(), 0.0, 1e-9);
  EXPECT_THROW(toLevel(p, -1), std::invalid_argument);
}

TEST(ScaledRefinerTest, MeasuresTheRopesWidthFromAStartBesideIt) {
  for (const int thickness : {6, 12, 24}) {
    const PixelPoints truth = curve(640, 480);
    cv::Mat image(480, 640, CV_8UC3, cv::Scalar(35, 30, 30));
    draw(&image, truth, cv::Scalar(60, 190, 80), thickness);
    const WidthMeasurement m = measureRopeWidth(image, chord65(clicked(truth, 6.0, 3)));
    EXPECT_NEAR(m.width_px, thickness, 0.15 * thickness + 1.0) << thickness << " px";
    EXPECT_GE(m.found, 28);  // of 32
  }
  const cv::Mat empty(480, 640, CV_8UC3, cv::Scalar(35, 30, 30));
  EXPECT_THROW(measureRopeWidth(empty, curve(640, 480)), std::invalid_argument);
}

TEST(ScaledRefinerTest, AThinRopeIsRefinedAsRopeRefinerRefinesIt) {
  const PixelPoints truth = wavyRope(224);
  // OpenCV draws a 2 px anti-aliased line about 3.5 px wide (the simulator's rope: about 3).
  const cv::Mat image = drawRope(truth, 224, cv::Scalar(220, 30, 30), cv::Scalar(250, 250, 250), 2);
  const PixelPoints start = truth.rowwise() + Eigen::RowVector2d(2.0, -1.5);
  const ScaledRefinerResult scaled = ScaledRefiner().refine(image, start);
  EXPECT_EQ(scaled.level, 0);
  EXPECT_EQ(scaled.scale, 1.0);
  EXPECT_TRUE(scaled.width_measured);
  const RopeRefinerResult plain = RopeRefiner().refine(image, start);
  EXPECT_EQ((scaled.refined.points - plain.points).norm(), 0.0);
}

TEST(ScaledRefinerTest, AWideRopeIsRefinedOnAPyramidLevelAndFinishedSmooth) {
  const PixelPoints truth = curve(640, 480);
  cv::Mat image(480, 640, CV_8UC3, cv::Scalar(35, 30, 30));
  draw(&image, truth, cv::Scalar(60, 190, 80), 18);
  const PixelPoints start = clicked(truth, 6.0, 1);
  const ScaledRefinerResult result = ScaledRefiner().refine(image, start);
  EXPECT_EQ(result.level, 2);  // 18 px: 4.5 px on level 2
  EXPECT_GT(result.finish_iterations, 0);
  EXPECT_TRUE(result.followed_rope);
  EXPECT_LT(median(distancesToPolyline(result.refined.points, truth)), 1.5);
  EXPECT_LT(median(distancesToPolyline(result.refined.points, truth)),
            0.5 * median(distancesToPolyline(chord65(start), truth)));
  // No zigzag: no turn between neighbouring segments above 60 degrees.
  for (Eigen::Index i = 1; i + 1 < 65; ++i) {
    const Eigen::RowVector2d a = result.refined.points.row(i) - result.refined.points.row(i - 1);
    const Eigen::RowVector2d b = result.refined.points.row(i + 1) - result.refined.points.row(i);
    EXPECT_GT(a.dot(b) / (a.norm() * b.norm()), 0.5) << "turn at point " << i;
  }
}

TEST(ScaledRefinerTest, KeepsToTheRopeItStartedOnBesideAnotherOfTheSameColour) {
  const PixelPoints mine = curve(640, 480), other = curve(640, 480, 42.0);
  cv::Mat image(480, 640, CV_8UC3, cv::Scalar(35, 30, 30));
  draw(&image, mine, cv::Scalar(60, 190, 80), 14);
  draw(&image, other, cv::Scalar(60, 190, 80), 14);
  for (const unsigned seed : {1u, 2u, 3u}) {
    const PixelPoints start = clicked(mine, 6.0, seed);
    const ScaledRefinerResult result = ScaledRefiner().refine(image, start);
    const Eigen::VectorXd to_mine = distancesToPolyline(result.refined.points, mine);
    const Eigen::VectorXd to_other = distancesToPolyline(result.refined.points, other);
    EXPECT_TRUE((to_mine.array() < to_other.array()).all()) << "seed " << seed;
    EXPECT_LT(to_mine.segment(3, 59).maxCoeff(), 0.5 * result.width_px) << "seed " << seed;
    EXPECT_LT(median(to_mine), 1.5) << "seed " << seed;
  }
}

TEST(ScaledRefinerTest, PassesAStraightCrossingStraightOn) {
  // A straight rope crossed at 70 degrees by another of the same colour.
  PixelPoints mine(2, 2), other(2, 2);
  mine << 60, 250, 580, 230;
  other << 250, 20, 410, 460;
  cv::Mat image(480, 640, CV_8UC3, cv::Scalar(35, 30, 30));
  draw(&image, other, cv::Scalar(60, 190, 80), 14);
  draw(&image, mine, cv::Scalar(60, 190, 80), 14);
  const PixelPoints truth = rope_common::resamplePolyline(rope_common::Polyline(mine), 65);
  for (const unsigned seed : {4u, 5u, 6u}) {
    const ScaledRefinerResult result = ScaledRefiner().refine(image, clicked(truth, 6.0, seed));
    // Straight on: no point leaves the rope for the other's arm (the ends, which may run past the
    // rope's rounded end, apart).
    const Eigen::VectorXd d = distancesToPolyline(result.refined.points, truth);
    EXPECT_LT(d.segment(3, 59).maxCoeff(), 0.5 * result.width_px) << "seed " << seed;
  }
}

TEST(ScaledRefinerTest, JoinsClickedPointsAlongTheRope) {
  // A rope bent into a U: its two ends' chord runs across the table; the path stays on the rope.
  PixelPoints u(200, 2);
  for (int i = 0; i < 200; ++i) {
    const double a = M_PI * i / 199.0;
    u.row(i) << 320 + 150 * std::cos(a), 140 + 200 * std::sin(a);
  }
  cv::Mat image(480, 640, CV_8UC3, cv::Scalar(35, 30, 30));
  draw(&image, u, cv::Scalar(60, 190, 80), 10);
  PixelPoints ends(2, 2);
  ends << u(0, 0) + 3, u(0, 1) - 2, u(199, 0) - 2, u(199, 1) + 3;
  const TwoClusterColorModel model = fitAroundChain(image, chord65(u), 40.0);
  const PixelPoints path = ropePath(image, ends, model, 5.5);
  EXPECT_EQ((path.row(0) - ends.row(0)).norm(), 0.0);
  EXPECT_EQ((path.bottomRows(1) - ends.bottomRows(1)).norm(), 0.0);
  EXPECT_LT(distancesToPolyline(path.middleRows(3, path.rows() - 6), u).maxCoeff(),
            4.0);  // half width 5
  EXPECT_GT(distancesToPolyline(chord65(ends), u).maxCoeff(), 100.0);
  // Refined from the two ends alone, the chain lies along the U.
  const ScaledRefinerResult result = ScaledRefiner().refine(image, ends);
  EXPECT_TRUE(result.followed_rope);
  EXPECT_LT(median(distancesToPolyline(result.refined.points, u)), 1.5);
  EXPECT_THROW(ropePath(image, ends.topRows(1), model), std::invalid_argument);
}

TEST(ScaledRefinerTest, RejectsBadOptions) {
  ScaleOptions bad;
  bad.width_px = -1.0;
  EXPECT_THROW(ScaledRefiner(RopeRefinerOptions(), bad), std::invalid_argument);
  bad = ScaleOptions();
  bad.tuned_width_px = 0.0;
  EXPECT_THROW(ScaledRefiner(RopeRefinerOptions(), bad), std::invalid_argument);
  bad = ScaleOptions();
  bad.finish_iterations = -2;
  EXPECT_THROW(ScaledRefiner(RopeRefinerOptions(), bad), std::invalid_argument);
  EXPECT_THROW(scaledOptions(RopeRefinerOptions(), 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace rope_estimator_cpp
