// The two-Gaussian colour model of the image loss (paper Sec. III-B): a rope cluster and a
// background cluster in RGB (values in [0, 1]), each with a weight, a mean and a full 3 x 3
// covariance. The M step fits them to pixels weighted by the render (rope: P, background: 1 - P);
// the E step gives each pixel's rope responsibility P_new.
#pragma once

#include <Eigen/Core>

namespace rope_estimator_cpp {

struct ColorGaussian {
  double weight = 0.5;                                       ///< alpha_k
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();            ///< mu_k, RGB in [0, 1]
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();  ///< Sigma_k
};

class TwoClusterColorModel {
 public:
  /// Added to each covariance's diagonal: keeps a cluster of near-identical colours (a solid
  /// rendered rope) invertible. RGB units in [0, 1]^2.
  static constexpr double kCovarianceFloor = 1e-4;

  /// M step. `colors` is 3 x N (RGB in [0, 1]), `rope_weight` the N memberships w_1 = P (the
  /// background's are 1 - P). Throws std::invalid_argument when either cluster has no weight.
  void fit(const Eigen::Matrix<double, 3, Eigen::Dynamic>& colors,
           const Eigen::VectorXd& rope_weight);

  /// E step: alpha_1 N(x | rope) / sum_k alpha_k N(x | k), for an RGB colour in [0, 1].
  double ropeResponsibility(const Eigen::Vector3d& color) const;

  /// The E step of every column of `colors` (3 x N) into `out` (N), the exponentials taken
  /// together (vector_math.h).
  void ropeResponsibilities(const Eigen::Matrix<double, 3, Eigen::Dynamic>& colors,
                            Eigen::VectorXd* out) const;

  /// Exchanges the rope and background clusters (their responsibilities become 1 - P_new).
  void swapClusters();

  const ColorGaussian& rope() const { return clusters_[0]; }
  const ColorGaussian& background() const { return clusters_[1]; }

 private:
  ColorGaussian clusters_[2];
  Eigen::Matrix3d inverse_[2];
  double log_normalizer_[2] = {0.0, 0.0};  // log(alpha) - 0.5 log det(2 pi Sigma)
};

}  // namespace rope_estimator_cpp
