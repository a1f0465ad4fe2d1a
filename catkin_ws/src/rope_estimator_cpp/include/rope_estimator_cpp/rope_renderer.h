// The differentiable rope renderer of the paper's image loss (Sec. III-B):
//   P(u, v) = max_j exp(-d_j(u, v)^2 / sigma^2),
// d_j the distance from the centre of pixel (u, v) to segment j of the polyline. Evaluated only in
// a band of `radius_sigmas` sigma around the rope (beyond it P < exp(-radius_sigmas^2)).
// Points are in pixels of the image (u right, v down, the centre of pixel (i, j) at (i, j)).
#pragma once

#include <vector>

#include <Eigen/Core>

namespace rope_estimator_cpp {

/// Rows are ordered points (u, v) in pixels; at least 2.
using PixelPoints = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

/// The render over the band: one entry per pixel within the band, in row-major pixel order.
struct RopeRender {
  int width = 0;
  int height = 0;
  std::vector<int> pixel;    ///< v * width + u
  std::vector<double> p;     ///< P at that pixel
  std::vector<int> segment;  ///< the segment j that attains the max
};

class RopeRenderer {
 public:
  /// @param sigma_px the render's width, pixels (> 0)
  /// @param radius_sigmas half-width of the band, in sigmas (> 0)
  explicit RopeRenderer(double sigma_px, double radius_sigmas = 8.0);

  double sigmaPx() const { return sigma_px_; }
  double radiusPx() const { return sigma_px_ * radius_sigmas_; }

  /// Renders `points` into a width x height image. Throws std::invalid_argument for fewer than
  /// 2 points, a non-finite point or an empty image.
  RopeRender render(const PixelPoints& points, int width, int height) const;

  /// Adds sum_k dl_dp[k] * dP_k / d(points) to `gradient` (same shape as points), for the
  /// render of the same points.
  void backward(const RopeRender& render, const PixelPoints& points,
                const std::vector<double>& dl_dp, PixelPoints* gradient) const;

 private:
  double sigma_px_;
  double radius_sigmas_;
};

}  // namespace rope_estimator_cpp
