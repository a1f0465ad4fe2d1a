// The self-supervised image loss (paper Sec. III-B) and the paper's L2 comparison, with their
// analytic gradients with respect to the rope's points (pixels).
//
// GMM loss: with the render P, the colour model fitted to P (M step) and the rope responsibility
// P_new of each pixel (E step, a fixed target):
//   L = sum_pixels -log(P P_new + (1 - P)(1 - P_new)) + log(1 - P_new).
// The second term is the same sum for an empty render (P = 0): it does not depend on the rope, so
// the gradient is the paper's, but L is exactly 0 where the render is 0. Summing over the band
// around the rope is then the sum over the whole image, L is continuous as pixels enter and leave
// the band, and a good fit is negative (the paper's thresholds are "always negative").
// L2 loss: L = sum_pixels |x - (P mu_1 + (1 - P) mu_2)|^2 - |x - mu_2|^2 (the same baseline).
//
// Occlusion (clip_occlusion): the per-pixel dL/dP is clipped at 0 from above. dL/dP > 0 only where
// the pixel's colour belongs to the background (P_new < 1/2 for GMM), which pushes the render off
// that pixel; clipped, a covered pixel of background colour (an occluder over the rope) exerts no
// force, while rope-coloured pixels (dL/dP < 0) attract.
//
// Colour statistics: the M step uses every pixel of the band (distance < radius_sigmas * sigma to
// the rope; 8 sigma by default): rope and nearby background, not the whole image. The clusters
// start from the render's memberships (w_1 = P) and are refined by `em_iterations` rounds of EM on
// the band's colours (E step, then M step with the responsibilities), so that a render a few
// pixels off the rope, whose P covers mostly background, still yields a rope cluster and a
// background cluster rather than two blends. Such a fit can come out the wrong way round (the
// "rope" cluster the background's colour); with rope_is_minority the cluster with the smaller
// weight is taken as the rope after EM (in a band of 4-8 sigma around a rope about 2 sigma wide
// the rope covers a quarter of the pixels or less). P_new of the last E step is the fixed target.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "rope_estimator_cpp/color_model.h"
#include "rope_estimator_cpp/rope_renderer.h"

namespace rope_estimator_cpp {

enum class LossKind { kGmm, kL2 };

struct ImageLossOptions {
  LossKind kind = LossKind::kGmm;
  double sigma_px = 2.0;       ///< render width, pixels
  double radius_sigmas = 8.0;  ///< band half-width, sigmas
  bool clip_occlusion = true;
  int em_iterations = 3;         ///< EM rounds after the M step from the render
  bool rope_is_minority = true;  ///< after EM, the lighter cluster is the rope
};

/// Per-pixel E step of one fixed colour model (its clamped P_new), filled as pixels are first
/// needed: a refiner that holds the model for several evaluations computes each pixel's target
/// once. Valid for one image and one model; `reset` before using it with another (O(1) unless
/// the size changes: entries carry the generation they were computed in).
class TargetCache {
 public:
  void reset(int width, int height);
  bool matches(int width, int height) const { return width_ == width && height_ == height; }
  struct Entry {
    double target = 0.0;          ///< clamped P_new
    double log_background = 0.0;  ///< log(1 - target)
    unsigned generation = 0;      ///< computed for this generation (0: never)
  };
  /// The entry of `pixel`, computed with `model` from `color` on first use.
  const Entry& at(int pixel, const Eigen::Vector3d& color, const TwoClusterColorModel& model);

 private:
  int width_ = 0, height_ = 0;
  unsigned generation_ = 0;
  std::vector<Entry> value_;
};

struct ImageLossResult {
  double loss = 0.0;
  PixelPoints gradient;        ///< dL / d(points), pixels
  TwoClusterColorModel model;  ///< the M step's clusters
  int band_pixels = 0;
};

class ImageLoss {
 public:
  explicit ImageLoss(const ImageLossOptions& options = ImageLossOptions());
  const ImageLossOptions& options() const { return options_; }

  /// Loss and gradient of `points` (pixels) for an RGB image (CV_8UC3 or CV_32FC3 in [0, 1]).
  /// The colour model is fitted to the render of these points. Throws std::invalid_argument for
  /// another image type or a rope whose band misses the image.
  ImageLossResult evaluate(const cv::Mat& rgb, const PixelPoints& points) const;

  /// The colour model `evaluate` would fit to the render of `points` (M step from the render,
  /// the EM rounds, rope_is_minority).
  TwoClusterColorModel fitModel(const cv::Mat& rgb, const PixelPoints& points) const;

  /// The same with a given colour model (no M step): what finite differences check, and what a
  /// refiner that holds the model uses. `cache`, when given, holds the model's per-pixel targets
  /// (reset when its size disagrees with the image's).
  ImageLossResult evaluateWithModel(const cv::Mat& rgb, const PixelPoints& points,
                                    const TwoClusterColorModel& model,
                                    TargetCache* cache = nullptr) const;

 private:
  ImageLossResult evaluateRender(const cv::Mat& rgb32, const PixelPoints& points,
                                 const RopeRender& render, const TwoClusterColorModel& model,
                                 TargetCache* cache) const;
  TwoClusterColorModel fitToRender(const cv::Mat& rgb32, const RopeRender& render) const;
  ImageLossOptions options_;
  RopeRenderer renderer_;
};

/// The image as CV_32FC3 in [0, 1] (converted from CV_8UC3); throws for other types.
cv::Mat toFloatRgb(const cv::Mat& rgb);

}  // namespace rope_estimator_cpp
