#include "rope_estimator_cpp/image_loss.h"

#include "rope_estimator_cpp/vector_math.h"

#include <algorithm>
#include <climits>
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

void TargetCache::reset(int width, int height) {
  if (width != width_ || height != height_ || generation_ == UINT_MAX) {
    width_ = width;
    height_ = height;
    value_.assign(static_cast<std::size_t>(width) * height, Entry());
    generation_ = 0;
  }
  ++generation_;
}

const TargetCache::Entry& TargetCache::at(int pixel, const Eigen::Vector3d& color,
                                          const TwoClusterColorModel& model) {
  Entry& e = value_[static_cast<std::size_t>(pixel)];
  if (e.generation != generation_) {
    e.generation = generation_;
    e.target = std::clamp(model.ropeResponsibility(color), kResponsibilityFloor,
                          1.0 - kResponsibilityFloor);
    e.log_background = std::log(1.0 - e.target);
  }
  return e;
}

TwoClusterColorModel ImageLoss::fitToRender(const cv::Mat& rgb32, const RopeRender& render) const {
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
    model.ropeResponsibilities(colors, &weights);
    model.fit(colors, weights);
  }
  if (options_.rope_is_minority && model.rope().weight > model.background().weight)
    model.swapClusters();
  return model;
}

ImageLossResult ImageLoss::evaluate(const cv::Mat& rgb, const PixelPoints& points) const {
  const cv::Mat rgb32 = toFloatRgb(rgb);
  const RopeRender render = renderer_.render(points, rgb32.cols, rgb32.rows);
  return evaluateRender(rgb32, points, render, fitToRender(rgb32, render), nullptr);
}

TwoClusterColorModel ImageLoss::fitModel(const cv::Mat& rgb, const PixelPoints& points) const {
  const cv::Mat rgb32 = toFloatRgb(rgb);
  return fitToRender(rgb32, renderer_.render(points, rgb32.cols, rgb32.rows));
}

ImageLossResult ImageLoss::evaluateWithModel(const cv::Mat& rgb, const PixelPoints& points,
                                             const TwoClusterColorModel& model,
                                             TargetCache* cache) const {
  const cv::Mat rgb32 = toFloatRgb(rgb);
  if (cache && !cache->matches(rgb32.cols, rgb32.rows)) cache->reset(rgb32.cols, rgb32.rows);
  return evaluateRender(rgb32, points, renderer_.render(points, rgb32.cols, rgb32.rows), model,
                        cache);
}

ImageLossResult ImageLoss::evaluateRender(const cv::Mat& rgb32, const PixelPoints& points,
                                          const RopeRender& render,
                                          const TwoClusterColorModel& model,
                                          TargetCache* cache) const {
  ImageLossResult result;
  result.model = model;
  result.band_pixels = static_cast<int>(render.pixel.size());
  std::vector<double> dl_dp(render.pixel.size());
  // GMM: q and log(1 - P_new) per pixel, their logarithms taken together after the loop.
  std::vector<double> q_all, log_background_all;
  if (options_.kind == LossKind::kGmm) {
    q_all.resize(render.pixel.size());
    log_background_all.resize(render.pixel.size());
  }
  const Eigen::Vector3d mu1 = model.rope().mean, mu2 = model.background().mean;
  for (std::size_t k = 0; k < render.pixel.size(); ++k) {
    const Eigen::Vector3d x = colorAt(rgb32, render.pixel[k]);
    const double p = render.p[k];
    double g;
    if (options_.kind == LossKind::kGmm) {
      double target, log_background;
      if (cache) {
        const TargetCache::Entry& e = cache->at(render.pixel[k], x, model);
        target = e.target;
        log_background = e.log_background;
      } else {
        target = std::clamp(model.ropeResponsibility(x), kResponsibilityFloor,
                            1.0 - kResponsibilityFloor);
        log_background = std::log(1.0 - target);
      }
      const double q = p * target + (1.0 - p) * (1.0 - target);
      q_all[k] = q;
      log_background_all[k] = log_background;
      g = -(2.0 * target - 1.0) / q;
    } else {
      const Eigen::Vector3d residual = x - (p * mu1 + (1.0 - p) * mu2);
      result.loss += residual.squaredNorm() - (x - mu2).squaredNorm();
      g = -2.0 * residual.dot(mu1 - mu2);
    }
    dl_dp[k] = options_.clip_occlusion ? std::min(g, 0.0) : g;
  }
  if (options_.kind == LossKind::kGmm) {
    logArray(q_all.data(), q_all.data(), q_all.size());
    for (std::size_t k = 0; k < q_all.size(); ++k) result.loss += -q_all[k] + log_background_all[k];
  }
  result.gradient = PixelPoints::Zero(points.rows(), 2);
  renderer_.backward(render, points, dl_dp, &result.gradient);
  return result;
}

}  // namespace rope_estimator_cpp
