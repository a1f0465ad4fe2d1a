#include "rope_estimator_cpp/chain_regularizer.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace rope_estimator_cpp {

ChainRegularizer::ChainRegularizer(const ChainRegularizerOptions& options) : options_(options) {}

double ChainRegularizer::evaluate(const PixelPoints& points, PixelPoints* gradient) const {
  double r = 0.0;
  const Eigen::Index n = points.rows();
  const Eigen::Index segments = n - 1;
  Eigen::VectorXd lengths(segments);
  for (Eigen::Index j = 0; j < segments; ++j)
    lengths[j] = (points.row(j + 1) - points.row(j)).norm();
  const double mean = lengths.mean();
  if (!(mean > 0.0)) throw std::invalid_argument("rope has zero length: all its points coincide");
  // r_j = l_j / mean - 1 sums to 0, so dR/dl_k = (2 w / mean) (r_k - sum_j r_j^2 / segments).
  const Eigen::VectorXd rel = lengths.array() / mean - 1.0;
  const double sum_sq = rel.squaredNorm();
  r += options_.length_weight * sum_sq;
  // The known length's term adds the same 2 w' (L / L0 - 1) / L0 to every segment's dR/dl_j.
  double known_dr_dl = 0.0;
  if (options_.rope_length_px > 0.0) {
    const double excess = lengths.sum() / options_.rope_length_px - 1.0;
    r += options_.rope_length_weight * excess * excess;
    known_dr_dl = 2.0 * options_.rope_length_weight * excess / options_.rope_length_px;
  }
  for (Eigen::Index j = 0; j < segments; ++j) {
    if (lengths[j] <= 0.0) continue;
    const double dr_dl =
        2.0 * options_.length_weight / mean * (rel[j] - sum_sq / segments) + known_dr_dl;
    const Eigen::RowVector2d g = dr_dl * (points.row(j + 1) - points.row(j)) / lengths[j];
    gradient->row(j + 1) += g;
    gradient->row(j) -= g;
  }
  const double c_max = std::cos(options_.max_bend_rad);
  for (Eigen::Index i = 1; i + 1 < n; ++i) {
    const Eigen::RowVector2d e1 = points.row(i) - points.row(i - 1);
    const Eigen::RowVector2d e2 = points.row(i + 1) - points.row(i);
    const double n1 = e1.norm(), n2 = e2.norm();
    if (n1 <= 0.0 || n2 <= 0.0) continue;
    const double c = e1.dot(e2) / (n1 * n2);
    const double excess = c_max - c;
    if (excess <= 0.0 && options_.smooth_weight == 0.0) continue;
    r += options_.smooth_weight * (1.0 - c);
    // dR/dc = -2 w excess - w_s; dc/de1 = e2 / (n1 n2) - c e1 / n1^2, dc/de2 likewise.
    double f = -options_.smooth_weight;
    if (excess > 0.0) {
      r += options_.bending_weight * excess * excess;
      f -= 2.0 * options_.bending_weight * excess;
    }
    const Eigen::RowVector2d dc_de1 = e2 / (n1 * n2) - c * e1 / (n1 * n1);
    const Eigen::RowVector2d dc_de2 = e1 / (n1 * n2) - c * e2 / (n2 * n2);
    gradient->row(i - 1) -= f * dc_de1;
    gradient->row(i) += f * (dc_de1 - dc_de2);
    gradient->row(i + 1) += f * dc_de2;
  }
  if (options_.wiggle_weight > 0.0 && n >= 4) {
    // phi_i = angle(e2) - angle(e1) at joint i, in (-pi, pi]; d angle(e) / de = perp(e) / |e|^2.
    Eigen::VectorXd phi = Eigen::VectorXd::Zero(n), dr_dphi = Eigen::VectorXd::Zero(n);
    for (Eigen::Index i = 1; i + 1 < n; ++i) {
      const Eigen::RowVector2d e1 = points.row(i) - points.row(i - 1);
      const Eigen::RowVector2d e2 = points.row(i + 1) - points.row(i);
      phi[i] = std::atan2(e1.x() * e2.y() - e1.y() * e2.x(), e1.dot(e2));
    }
    for (Eigen::Index i = 1; i + 2 < n; ++i) {
      const double d = phi[i] - phi[i + 1];
      r += options_.wiggle_weight * d * d;
      dr_dphi[i] += 2.0 * options_.wiggle_weight * d;
      dr_dphi[i + 1] -= 2.0 * options_.wiggle_weight * d;
    }
    for (Eigen::Index i = 1; i + 1 < n; ++i) {
      const Eigen::RowVector2d e1 = points.row(i) - points.row(i - 1);
      const Eigen::RowVector2d e2 = points.row(i + 1) - points.row(i);
      const double n1 = e1.squaredNorm(), n2 = e2.squaredNorm();
      if (n1 <= 0.0 || n2 <= 0.0) continue;
      const Eigen::RowVector2d dphi_de1 = -Eigen::RowVector2d(-e1.y(), e1.x()) / n1;
      const Eigen::RowVector2d dphi_de2 = Eigen::RowVector2d(-e2.y(), e2.x()) / n2;
      gradient->row(i - 1) -= dr_dphi[i] * dphi_de1;
      gradient->row(i) += dr_dphi[i] * (dphi_de1 - dphi_de2);
      gradient->row(i + 1) += dr_dphi[i] * dphi_de2;
    }
  }
  return r;
}

}  // namespace rope_estimator_cpp
