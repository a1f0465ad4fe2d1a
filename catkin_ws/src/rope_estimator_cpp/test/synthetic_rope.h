// Synthetic images for the estimator's tests: a rope drawn with OpenCV along a known polyline.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "rope_estimator_cpp/rope_renderer.h"

namespace rope_estimator_cpp {

/// A wavy 65-point rope across a size x size image, pixels, its points equally spaced along it
/// (as every rope state is).
inline PixelPoints wavyRope(int size, double phase = 0.0) {
  constexpr int kDense = 2000;
  PixelPoints dense(kDense, 2);
  std::vector<double> arc(kDense, 0.0);
  for (int i = 0; i < kDense; ++i) {
    const double s = i / (kDense - 1.0);
    dense.row(i) << 0.15 * size + 0.7 * size * s,
        0.5 * size + 0.12 * size * std::sin(2 * M_PI * s + phase);
    if (i > 0) arc[i] = arc[i - 1] + (dense.row(i) - dense.row(i - 1)).norm();
  }
  PixelPoints p(65, 2);
  int j = 1;
  for (int i = 0; i < 65; ++i) {
    const double target = arc.back() * i / 64.0;
    while (j < kDense - 1 && arc[j] < target) ++j;
    const double t = (target - arc[j - 1]) / (arc[j] - arc[j - 1]);
    p.row(i) = (1.0 - t) * dense.row(j - 1) + t * dense.row(j);
  }
  return p;
}

/// RGB image (CV_8UC3): `rope_rgb` polyline `thickness` px wide on a `background` field.
inline cv::Mat drawRope(const PixelPoints& points, int size, const cv::Scalar& rope_rgb,
                        const cv::Scalar& background, int thickness = 4) {
  cv::Mat image(size, size, CV_8UC3, background);
  constexpr int kShift = 4;
  for (Eigen::Index i = 1; i < points.rows(); ++i)
    cv::line(
        image,
        cv::Point(static_cast<int>(points(i - 1, 0) * 16), static_cast<int>(points(i - 1, 1) * 16)),
        cv::Point(static_cast<int>(points(i, 0) * 16), static_cast<int>(points(i, 1) * 16)),
        rope_rgb, thickness, cv::LINE_AA, kShift);
  return image;
}

/// Each point's distance to the polyline `line` (how far off the rope, not along it), pixels.
inline Eigen::VectorXd distancesToPolyline(const PixelPoints& points, const PixelPoints& line) {
  Eigen::VectorXd out(points.rows());
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    double best = INFINITY;
    for (Eigen::Index j = 0; j + 1 < line.rows(); ++j) {
      const Eigen::RowVector2d e = line.row(j + 1) - line.row(j);
      const double t = std::clamp((points.row(i) - line.row(j)).dot(e) / e.squaredNorm(), 0.0, 1.0);
      best = std::min(best, (points.row(i) - (line.row(j) + t * e)).norm());
    }
    out[i] = best;
  }
  return out;
}

}  // namespace rope_estimator_cpp
