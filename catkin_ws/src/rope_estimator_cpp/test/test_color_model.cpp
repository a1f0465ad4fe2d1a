// Tests of rope_estimator_cpp/color_model.h on synthetic clusters.
#include <random>

#include <gtest/gtest.h>

#include "rope_estimator_cpp/color_model.h"

namespace rope_estimator_cpp {
namespace {

TEST(ColorModelTest, MStepRecoversTheClustersAndEStepSeparatesThem) {
  std::mt19937_64 rng(2);
  std::normal_distribution<double> noise(0.0, 0.03);
  const int rope = 200, background = 800;
  Eigen::Matrix<double, 3, Eigen::Dynamic> colors(3, rope + background);
  Eigen::VectorXd w(rope + background);
  for (int i = 0; i < rope + background; ++i) {
    const Eigen::Vector3d base =
        i < rope ? Eigen::Vector3d(0.85, 0.1, 0.1) : Eigen::Vector3d(0.95, 0.95, 0.9);
    colors.col(i) = base + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    w[i] = i < rope ? 1.0 : 0.0;
  }
  TwoClusterColorModel model;
  model.fit(colors, w);
  EXPECT_NEAR(model.rope().weight, 0.2, 1e-12);
  EXPECT_TRUE(model.rope().mean.isApprox(Eigen::Vector3d(0.85, 0.1, 0.1), 0.02));
  EXPECT_NEAR(model.rope().covariance(0, 0), 0.03 * 0.03 + TwoClusterColorModel::kCovarianceFloor,
              3e-4);
  EXPECT_GT(model.ropeResponsibility({0.8, 0.15, 0.1}), 0.999);
  EXPECT_LT(model.ropeResponsibility({0.95, 0.9, 0.92}), 0.001);
  // The responsibility is a proper posterior: at the midpoint of two equal clusters it is 1/2.
  TwoClusterColorModel symmetric;
  Eigen::Matrix<double, 3, Eigen::Dynamic> two(3, 4);
  two << 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1;
  two(0, 1) = 0.1;
  two(0, 3) = 0.9;
  symmetric.fit(two, Eigen::Vector4d(1, 1, 0, 0));
  EXPECT_NEAR(symmetric.ropeResponsibility(Eigen::Vector3d(0.5, 0.5, 0.5)), 0.5, 1e-9);
}

TEST(ColorModelTest, AnEmptyClusterIsAnError) {
  TwoClusterColorModel model;
  Eigen::Matrix<double, 3, Eigen::Dynamic> colors =
      Eigen::Matrix<double, 3, Eigen::Dynamic>::Random(3, 5);
  EXPECT_THROW(model.fit(colors, Eigen::VectorXd::Zero(5)), std::invalid_argument);
  EXPECT_THROW(model.fit(colors, Eigen::VectorXd::Ones(5)), std::invalid_argument);
  EXPECT_THROW(model.fit(colors, Eigen::VectorXd::Ones(4)), std::invalid_argument);
}

}  // namespace
}  // namespace rope_estimator_cpp
