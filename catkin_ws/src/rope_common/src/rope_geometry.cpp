#include "rope_common/rope_geometry.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rope_common {

double polylineLength(const Polyline& points) {
  double length = 0.0;
  for (Eigen::Index i = 1; i < points.rows(); ++i)
    length += (points.row(i) - points.row(i - 1)).norm();
  return length;
}

Polyline resamplePolyline(const Polyline& points, int count) {
  if (points.rows() < 2)
    throw std::invalid_argument("polyline has " + std::to_string(points.rows()) +
                                " points, expected at least 2");
  if (count < 2)
    throw std::invalid_argument("count is " + std::to_string(count) + ", expected >= 2");
  if (!points.allFinite()) throw std::invalid_argument("polyline has a non-finite point");
  const double total = polylineLength(points);
  if (!(total > 0.0)) throw std::invalid_argument("polyline has zero length");

  Polyline out(count, points.cols());
  out.row(0) = points.row(0);
  Eigen::Index segment = 1;
  double walked = 0.0;  // arc length at points.row(segment - 1)
  for (int k = 1; k < count - 1; ++k) {
    const double target = total * k / (count - 1);
    double seg_len = (points.row(segment) - points.row(segment - 1)).norm();
    while (walked + seg_len < target && segment < points.rows() - 1) {
      walked += seg_len;
      ++segment;
      seg_len = (points.row(segment) - points.row(segment - 1)).norm();
    }
    const double t = seg_len > 0.0 ? std::clamp((target - walked) / seg_len, 0.0, 1.0) : 0.0;
    out.row(k) = (1.0 - t) * points.row(segment - 1) + t * points.row(segment);
  }
  out.row(count - 1) = points.row(points.rows() - 1);
  return out;
}

RopePoints resampleToState(const Polyline& points) {
  if (points.cols() < 2)
    throw std::invalid_argument("polyline has " + std::to_string(points.cols()) +
                                " columns, expected x, y (and z)");
  return resamplePolyline(points, kNumRopePoints).leftCols<2>();
}

Polyline clampedCubicBSpline(const Polyline& control, int samples) {
  const int n = static_cast<int>(control.rows());
  constexpr int kDegree = 3;
  if (n <= kDegree)
    throw std::invalid_argument("b-spline has " + std::to_string(n) +
                                " control points, expected at least 4");
  if (samples < 2) throw std::invalid_argument("samples is " + std::to_string(samples));
  // Clamped uniform knots: degree + 1 zeros, the interior spaced evenly, degree + 1 ones.
  const int interior = n - kDegree - 1;
  std::vector<double> knots;
  knots.insert(knots.end(), kDegree + 1, 0.0);
  for (int i = 1; i <= interior; ++i) knots.push_back(static_cast<double>(i) / (interior + 1));
  knots.insert(knots.end(), kDegree + 1, 1.0);

  Polyline out(samples, control.cols());
  for (int s = 0; s < samples; ++s) {
    const double u = static_cast<double>(s) / (samples - 1);
    // The knot span containing u (the last span for u = 1).
    int span = kDegree;
    while (span < n - 1 && u >= knots[span + 1]) ++span;
    // de Boor's algorithm on the degree + 1 control points of the span.
    Polyline d = control.middleRows(span - kDegree, kDegree + 1);
    for (int r = 1; r <= kDegree; ++r) {
      for (int j = kDegree; j >= r; --j) {
        const int i = span - kDegree + j;
        const double denom = knots[i + kDegree + 1 - r] - knots[i];
        const double alpha = denom > 0.0 ? (u - knots[i]) / denom : 0.0;
        d.row(j) = (1.0 - alpha) * d.row(j - 1) + alpha * d.row(j);
      }
    }
    out.row(s) = d.row(kDegree);
  }
  return out;
}

namespace {

constexpr int kRopeSamples = 400;

/// `curve` scaled about its centroid to `length_m`; the same map applied to `control`.
void scaleToLength(double length_m, Polyline& curve, Polyline& control) {
  const double length = polylineLength(curve);
  const Eigen::RowVector2d centroid = curve.colwise().mean();
  const double scale = length_m / length;
  curve = ((curve.rowwise() - centroid) * scale).eval();
  control = ((control.rowwise() - centroid) * scale).eval();
}

}  // namespace

Polyline randomBSplineRope(std::mt19937_64& rng, const RandomRopeParams& params,
                           Polyline* control_out) {
  const double half = params.workspace_m / 2.0 - params.margin_m;
  if (!(params.length_m > 0.0) || !(half > 0.0))
    throw std::invalid_argument("random rope needs length_m > 0 and workspace_m > 2 margin_m");
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int attempt = 0; attempt < params.max_attempts; ++attempt) {
    Polyline control(params.control_points, 2);
    for (Eigen::Index i = 0; i < control.rows(); ++i)
      control.row(i) << (2.0 * unit(rng) - 1.0) * half, (2.0 * unit(rng) - 1.0) * half;
    Polyline curve = clampedCubicBSpline(control, kRopeSamples);
    if (!(polylineLength(curve) > 1e-6)) continue;
    scaleToLength(params.length_m, curve, control);
    const Eigen::RowVector2d low = curve.colwise().minCoeff();
    const Eigen::RowVector2d high = curve.colwise().maxCoeff();
    const Eigen::RowVector2d room = Eigen::RowVector2d::Constant(2.0 * half) - (high - low);
    if ((room.array() < 0.0).any()) continue;  // too large to fit: draw again
    const Eigen::RowVector2d shift(-half - low.x() + unit(rng) * room.x(),
                                   -half - low.y() + unit(rng) * room.y());
    curve.rowwise() += shift;
    if (control_out) *control_out = (control.rowwise() + shift).eval();
    return curve;
  }
  throw std::runtime_error("no random rope of length " + std::to_string(params.length_m) +
                           " m fits a workspace of " + std::to_string(params.workspace_m) +
                           " m in " + std::to_string(params.max_attempts) + " attempts");
}

Polyline perturbedBSplineRope(std::mt19937_64& rng, const RandomRopeParams& params,
                              const Polyline& control, double radius_m) {
  const double half = params.workspace_m / 2.0 - params.margin_m;
  if (!(params.length_m > 0.0) || !(half > 0.0))
    throw std::invalid_argument("random rope needs length_m > 0 and workspace_m > 2 margin_m");
  if (control.rows() < 4 || control.cols() != 2)
    throw std::invalid_argument("perturbed rope needs at least 4 planar control points, got " +
                                std::to_string(control.rows()) + " x " +
                                std::to_string(control.cols()));
  if (!(radius_m >= 0.0))
    throw std::invalid_argument("perturbation radius_m is " + std::to_string(radius_m) +
                                ", expected >= 0");
  constexpr double kPi = 3.14159265358979323846;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int attempt = 0; attempt < params.max_attempts; ++attempt) {
    Polyline moved = control;
    for (Eigen::Index i = 0; i < moved.rows(); ++i) {
      const double r = radius_m * std::sqrt(unit(rng));  // uniform over the disc
      const double angle = 2.0 * kPi * unit(rng);
      moved(i, 0) += r * std::cos(angle);
      moved(i, 1) += r * std::sin(angle);
    }
    Polyline curve = clampedCubicBSpline(moved, kRopeSamples);
    if (!(polylineLength(curve) > 1e-6)) continue;
    const Eigen::RowVector2d centroid = curve.colwise().mean();
    Polyline unused = moved;
    scaleToLength(params.length_m, curve, unused);
    curve.rowwise() += centroid;  // scaled about its own centroid, which stays where it was
    const Eigen::RowVector2d low = curve.colwise().minCoeff();
    const Eigen::RowVector2d high = curve.colwise().maxCoeff();
    if (((high - low).array() > 2.0 * half).any()) continue;  // too large to fit: draw again
    Eigen::RowVector2d shift = Eigen::RowVector2d::Zero();
    for (int axis = 0; axis < 2; ++axis) {
      if (low(axis) < -half) shift(axis) = -half - low(axis);
      if (high(axis) > half) shift(axis) = half - high(axis);
    }
    curve.rowwise() += shift;
    return curve;
  }
  throw std::runtime_error("no perturbed rope of length " + std::to_string(params.length_m) +
                           " m fits a workspace of " + std::to_string(params.workspace_m) +
                           " m in " + std::to_string(params.max_attempts) + " attempts");
}

double averageDeviation(const RopePoints& a, const RopePoints& b) {
  return (a - b).rowwise().norm().mean();
}

double maximumDeviation(const RopePoints& a, const RopePoints& b) {
  return (a - b).rowwise().norm().maxCoeff();
}

}  // namespace rope_common
