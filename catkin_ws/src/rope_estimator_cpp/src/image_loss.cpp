#include "rope_estimator_cpp/image_loss.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rope_estimator_cpp {
namespace {

constexpr double kResponsibilityFloor = 1e-6;  // P_new in [1e-6, 1 - 1e-6]: finite logarithms

Eigen::Vector3d colorAt(const cv::Mat& rgb32, int pixel) {
  const cv::Vec3f c = rgb32.at<cv::Vec3f>(pixel / rgb32.cols, pixel % rgb32.cols);
  return {c[0], c[1], c[2]};
}

}  // namespace

cv::Mat toFloatRgb(const cv::Mat& rgb) {
  if (rgb.type() == CV_32FC3) return rgb;
  if (rgb.type() != CV_8UC3)
    throw std::invalid_argument("image type is " + std::to_string(rgb.type()) +
                                ", expected 8-bit or float RGB (CV_8UC3 or CV_32FC3)");
  cv::Mat out;
  rgb.convertTo(out, CV_32FC3, 1.0 / 255.0);
  return out;
}

ImageLoss::ImageLoss(const ImageLossOptions& options)
    : options_(options), renderer_(options.sigma_px, options.radius_sigmas) {}

ImageLossResult ImageLoss::evaluate(const cv::Mat& rgb, const PixelPoints& points) const {
  const cv::Mat rgb32 = toFloatRgb(rgb);
  const RopeRender render = renderer_.render(points, rgb32.cols, rgb32.rows);
  if (render.pixel.empty())
    throw std::invalid_argument("the rope's band lies outside the " + std::to_string(rgb32.cols) +
                                " x " + std::to_string(rgb32.rows) + " image");
  Eigen::Matrix<double, 3, Eigen::Dynamic> colors(3, render.pixel.size());
  Eigen::VectorXd weights(render.pixel.size());
  for (std::size_t k = 0; k < render.pixel.size(); ++k) {
    colors.col(static_cast<Eigen::Index>(k)) = colorAt(rgb32, render.pixel[k]);
    weights[static_cast<Eigen::Index>(k)] = render.p[k];
  }
  TwoClusterColorModel model;
  model.fit(colors, weights);
  for (int round = 0; round < options_.em_iterations; ++round) {
    for (Eigen::Index k = 0; k < colors.cols(); ++k)
      weights[k] = model.ropeResponsibility(colors.col(k));
    model.fit(colors, weights);
  }
  if (options_.rope_is_minority && model.rope().weight > model.background().weight) model.swapClusters();
  return evaluateRender(rgb32, points, render, model);
}

ImageLossResult ImageLoss::evaluateWithModel(const cv::Mat& rgb, const PixelPoints& points,
                                             const TwoClusterColorModel& model) const {
  const cv::Mat rgb32 = toFloatRgb(rgb);
  return evaluateRender(rgb32, points, renderer_.render(points, rgb32.cols, rgb32.rows), model);
}

ImageLossResult ImageLoss::evaluateRender(const cv::Mat& rgb32, const PixelPoints& points,
                                          const RopeRender& render,
                                          const TwoClusterColorModel& model) const {
  ImageLossResult result;
  result.model = model;
  result.band_pixels = static_cast<int>(render.pixel.size());
  std::vector<double> dl_dp(render.pixel.size());
  const Eigen::Vector3d mu1 = model.rope().mean, mu2 = model.background().mean;
  for (std::size_t k = 0; k < render.pixel.size(); ++k) {
    const Eigen::Vector3d x = colorAt(rgb32, render.pixel[k]);
    const double p = render.p[k];
    double g;
    if (options_.kind == LossKind::kGmm) {
      const double target =
          std::clamp(model.ropeResponsibility(x), kResponsibilityFloor, 1.0 - kResponsibilityFloor);
      const double q = p * target + (1.0 - p) * (1.0 - target);
      result.loss += -std::log(q) + std::log(1.0 - target);
      g = -(2.0 * target - 1.0) / q;
    } else {
      const Eigen::Vector3d residual = x - (p * mu1 + (1.0 - p) * mu2);
      result.loss += residual.squaredNorm() - (x - mu2).squaredNorm();
      g = -2.0 * residual.dot(mu1 - mu2);
    }
    dl_dp[k] = options_.clip_occlusion ? std::min(g, 0.0) : g;
  }
  result.gradient = PixelPoints::Zero(points.rows(), 2);
  renderer_.backward(render, points, dl_dp, &result.gradient);
  return result;
}

}  // namespace rope_estimator_cpp
