#include "rope_estimator_cpp/rope_renderer.h"

#include "rope_estimator_cpp/vector_math.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rope_estimator_cpp {
namespace {

// Squared distance from (x, y) to segment a-b and the parameter t of the closest point.
inline double segmentDistance2(double x, double y, double ax, double ay, double bx, double by,
                               double* t_out) {
  const double ex = bx - ax, ey = by - ay;
  const double len2 = ex * ex + ey * ey;
  double t = len2 > 0.0 ? ((x - ax) * ex + (y - ay) * ey) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double dx = x - (ax + t * ex), dy = y - (ay + t * ey);
  *t_out = t;
  return dx * dx + dy * dy;
}

}  // namespace

RopeRenderer::RopeRenderer(double sigma_px, double radius_sigmas)
    : sigma_px_(sigma_px), radius_sigmas_(radius_sigmas) {
  if (!(sigma_px > 0.0) || !std::isfinite(sigma_px))
    throw std::invalid_argument("sigma_px is " + std::to_string(sigma_px) + ", expected > 0");
  if (!(radius_sigmas > 0.0))
    throw std::invalid_argument("radius_sigmas is " + std::to_string(radius_sigmas));
}

RopeRender RopeRenderer::render(const PixelPoints& points, int width, int height) const {
  if (points.rows() < 2)
    throw std::invalid_argument("rope has " + std::to_string(points.rows()) +
                                " points, expected at least 2");
  if (!points.allFinite()) throw std::invalid_argument("rope has a non-finite point");
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("image is " + std::to_string(width) + " x " +
                                std::to_string(height));
  const double radius = radiusPx();
  const double radius2 = radius * radius;
  // The band's bounding box, then per-segment boxes inside it.
  const Eigen::RowVector2d low = points.colwise().minCoeff().array() - radius;
  const Eigen::RowVector2d high = points.colwise().maxCoeff().array() + radius;
  const int u0 = std::max(0, static_cast<int>(std::ceil(low.x())));
  const int v0 = std::max(0, static_cast<int>(std::ceil(low.y())));
  const int u1 = std::min(width - 1, static_cast<int>(std::floor(high.x())));
  const int v1 = std::min(height - 1, static_cast<int>(std::floor(high.y())));
  RopeRender out;
  out.width = width;
  out.height = height;
  if (u0 > u1 || v0 > v1) return out;  // the whole band lies outside the image
  const int bw = u1 - u0 + 1, bh = v1 - v0 + 1;
  std::vector<double> best(static_cast<std::size_t>(bw) * bh, radius2);
  // The segment as a double, the same width as the distance, so the loop below vectorises.
  std::vector<double> best_segment(best.size(), -1.0);
  for (Eigen::Index j = 0; j + 1 < points.rows(); ++j) {
    const double ax = points(j, 0), ay = points(j, 1), bx = points(j + 1, 0), by = points(j + 1, 1);
    const double ex = bx - ax, ey = by - ay, len2 = ex * ex + ey * ey;
    const double inv_len2 = len2 > 0.0 ? 1.0 / len2 : 0.0;
    const int su0 = std::max(u0, static_cast<int>(std::ceil(std::min(ax, bx) - radius)));
    const int su1 = std::min(u1, static_cast<int>(std::floor(std::max(ax, bx) + radius)));
    const int sv0 = std::max(v0, static_cast<int>(std::ceil(std::min(ay, by) - radius)));
    const int sv1 = std::min(v1, static_cast<int>(std::floor(std::max(ay, by) + radius)));
    const double segment = static_cast<double>(j);
    for (int v = sv0; v <= sv1; ++v) {
      double* row = &best[static_cast<std::size_t>(v - v0) * bw - u0];
      double* row_segment = &best_segment[static_cast<std::size_t>(v - v0) * bw - u0];
      const double wy = v - ay;
      for (int u = su0; u <= su1; ++u) {
        // The same arithmetic as segmentDistance2, with the segment's constants hoisted, and
        // written without branches so that it vectorises (with -fno-trapping-math).
        const double wx = u - ax;
        const double t = std::min(std::max((wx * ex + wy * ey) * inv_len2, 0.0), 1.0);
        const double dx = wx - t * ex, dy = wy - t * ey;
        const double d2 = dx * dx + dy * dy;
        // Ties go to the lower segment index, in every implementation.
        const double closer = d2 < row[u] ? 1.0 : 0.0;
        row[u] = std::min(d2, row[u]);
        row_segment[u] = closer * segment + (1.0 - closer) * row_segment[u];
      }
    }
  }
  const double inv_sigma2 = 1.0 / (sigma_px_ * sigma_px_);
  const std::size_t reserve = best.size() / 2;
  out.pixel.reserve(reserve);
  out.p.reserve(reserve);
  out.segment.reserve(reserve);
  for (int v = v0; v <= v1; ++v) {
    for (int u = u0; u <= u1; ++u) {
      const std::size_t k = static_cast<std::size_t>(v - v0) * bw + (u - u0);
      if (best_segment[k] < 0.0) continue;
      out.pixel.push_back(v * width + u);
      out.p.push_back(best[k]);  // d^2, made P below
      out.segment.push_back(static_cast<int>(best_segment[k]));
    }
  }
  scaledExp(out.p.data(), -inv_sigma2, out.p.data(), out.p.size());
  return out;
}

void RopeRenderer::backward(const RopeRender& render, const PixelPoints& points,
                            const std::vector<double>& dl_dp, PixelPoints* gradient) const {
  const double scale = 2.0 / (sigma_px_ * sigma_px_);
  for (std::size_t k = 0; k < render.pixel.size(); ++k) {
    const double g = dl_dp[k];
    if (g == 0.0) continue;
    const int j = render.segment[k];
    const double x = render.pixel[k] % render.width, y = render.pixel[k] / render.width;
    const double ax = points(j, 0), ay = points(j, 1), bx = points(j + 1, 0), by = points(j + 1, 1);
    double t;
    segmentDistance2(x, y, ax, ay, bx, by, &t);
    const double cx = ax + t * (bx - ax), cy = ay + t * (by - ay);
    // dP/da = P (2 / sigma^2) (x - c) (1 - t), dP/db = P (2 / sigma^2) (x - c) t (t optimal).
    const double f = g * render.p[k] * scale;
    (*gradient)(j, 0) += f * (x - cx) * (1.0 - t);
    (*gradient)(j, 1) += f * (y - cy) * (1.0 - t);
    (*gradient)(j + 1, 0) += f * (x - cx) * t;
    (*gradient)(j + 1, 1) += f * (y - cy) * t;
  }
}

}  // namespace rope_estimator_cpp
