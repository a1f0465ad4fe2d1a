// Rope geometry shared by the simulator, the estimator and the planner: arc-length resampling,
// random b-spline ropes, and the paper's deviation metrics. Plain Eigen, no ROS.
#pragma once

#include <random>

#include <Eigen/Core>

#include "rope_common/rope_state.h"

namespace rope_common {

/// Rows are points of an open polyline; 2 or 3 columns (metres).
using Polyline = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Sum of segment lengths of a polyline (metres).
double polylineLength(const Polyline& points);

/// `count` points at equal arc-length spacing along `points`, first and last kept.
/// Throws std::invalid_argument for fewer than 2 points, count < 2 or a zero-length polyline.
Polyline resamplePolyline(const Polyline& points, int count);

/// The 65-point state of a planar polyline (x, y columns; more columns are dropped after
/// resampling in 3-D). Throws like resamplePolyline.
RopePoints resampleToState(const Polyline& points);

/// A clamped uniform cubic b-spline through `control` (at least 4 rows), sampled at `samples`
/// parameter values from start to end.
Polyline clampedCubicBSpline(const Polyline& control, int samples);

/// Parameters of a random rope lying inside the square workspace centred on the table origin.
struct RandomRopeParams {
  double length_m = 1.0;     ///< rope length, metres
  double workspace_m = 1.0;  ///< side of the square workspace, metres
  double margin_m = 0.03;    ///< distance the rope keeps from the workspace edge, metres
  int control_points = 6;    ///< b-spline control points (the paper uses 6)
  int max_attempts = 1000;   ///< tries before giving up
};

/// A random planar b-spline rope of exactly `length_m` inside the workspace, as a dense
/// polyline (x, y). The control points are drawn in the workspace, the curve is scaled about its
/// centroid to the rope's length and shifted to a random place where it fits. Deterministic for a
/// given generator state. Throws std::runtime_error when no try fits (rope far too long).
/// `control_out`, when given, receives the control points of the returned curve (the drawn ones
/// scaled and shifted with it: clampedCubicBSpline of them is the returned polyline).
Polyline randomBSplineRope(std::mt19937_64& rng, const RandomRopeParams& params,
                           Polyline* control_out = nullptr);

/// A random b-spline rope near another: each of `control`'s points moved by an offset drawn
/// uniformly from a disc of radius `radius_m`, the curve scaled about its centroid to the rope's
/// length and then shifted by the least amount that puts it inside the workspace (drawn again
/// when it is too large to fit). radius_m = 0 gives the rope of `control` itself, at its length.
/// Deterministic for a given generator state. Throws std::invalid_argument for fewer than 4
/// control points or a negative radius, std::runtime_error when no try fits.
Polyline perturbedBSplineRope(std::mt19937_64& rng, const RandomRopeParams& params,
                              const Polyline& control, double radius_m);

/// mean_i |a_i - b_i| (the paper's average deviation), metres.
double averageDeviation(const RopePoints& a, const RopePoints& b);
/// max_i |a_i - b_i| (the paper's maximum deviation), metres.
double maximumDeviation(const RopePoints& a, const RopePoints& b);

}  // namespace rope_common
