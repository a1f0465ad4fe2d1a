#include "rope_estimator_cpp/color_model.h"

#include "rope_estimator_cpp/vector_math.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/Dense>

namespace rope_estimator_cpp {

void TwoClusterColorModel::fit(const Eigen::Matrix<double, 3, Eigen::Dynamic>& colors,
                               const Eigen::VectorXd& rope_weight) {
  if (colors.cols() != rope_weight.size())
    throw std::invalid_argument("colour model: " + std::to_string(colors.cols()) + " colours but " +
                                std::to_string(rope_weight.size()) + " weights");
  // One pass: per cluster the weight, the weighted sum and the weighted sum of outer products;
  // then Sigma = E_w[x x^T] - mu mu^T (colours lie in [0, 1], so this loses nothing that matters
  // next to the covariance floor).
  double mass[2] = {0.0, 0.0};
  Eigen::Vector3d sum[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  Eigen::Matrix3d outer[2] = {Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero()};
  for (Eigen::Index i = 0; i < colors.cols(); ++i) {
    const Eigen::Vector3d x = colors.col(i);
    const double w[2] = {rope_weight[i], 1.0 - rope_weight[i]};
    for (int k = 0; k < 2; ++k) {
      mass[k] += w[k];
      sum[k] += w[k] * x;
      outer[k].noalias() += (w[k] * x) * x.transpose();
    }
  }
  const double total = static_cast<double>(colors.cols());
  for (int k = 0; k < 2; ++k) {
    if (!(mass[k] > 1e-9))
      throw std::invalid_argument(std::string("colour model: the ") +
                                  (k == 0 ? "rope" : "background") +
                                  " cluster has no weight (is the rope inside the image?)");
    ColorGaussian& c = clusters_[k];
    c.weight = mass[k] / total;
    c.mean = sum[k] / mass[k];
    c.covariance = outer[k] / mass[k] - c.mean * c.mean.transpose();
    c.covariance.diagonal().array() += kCovarianceFloor;
    inverse_[k] = c.covariance.inverse();
    log_normalizer_[k] =
        std::log(c.weight) - 0.5 * std::log((2.0 * M_PI * c.covariance).determinant());
  }
}

void TwoClusterColorModel::swapClusters() {
  std::swap(clusters_[0], clusters_[1]);
  std::swap(inverse_[0], inverse_[1]);
  std::swap(log_normalizer_[0], log_normalizer_[1]);
}

double TwoClusterColorModel::ropeResponsibility(const Eigen::Vector3d& color) const {
  double log_density[2];
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d d = color - clusters_[k].mean;
    log_density[k] = log_normalizer_[k] - 0.5 * d.dot(inverse_[k] * d);
  }
  // alpha_1 N_1 / (alpha_1 N_1 + alpha_2 N_2) = 1 / (1 + exp(l_2 - l_1)), stable for large gaps.
  return 1.0 / (1.0 + std::exp(log_density[1] - log_density[0]));
}

void TwoClusterColorModel::ropeResponsibilities(
    const Eigen::Matrix<double, 3, Eigen::Dynamic>& colors, Eigen::VectorXd* out) const {
  out->resize(colors.cols());
  for (Eigen::Index i = 0; i < colors.cols(); ++i) {
    double log_density[2];
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d d = colors.col(i) - clusters_[k].mean;
      log_density[k] = log_normalizer_[k] - 0.5 * d.dot(inverse_[k] * d);
    }
    (*out)[i] = log_density[1] - log_density[0];
  }
  scaledExp(out->data(), 1.0, out->data(), static_cast<std::size_t>(out->size()));
  *out = (1.0 + out->array()).inverse().matrix();
}

}  // namespace rope_estimator_cpp
