// Real-time refinement of a rope state against one image, in two stages:
//  1. rigid pre-alignment (rigid_iterations): the whole chain moved and turned about its
//     centroid, three parameters (translation in pixels, and the turn as the arc it makes at the
//     chain's radius of gyration, in pixels). The image decides across the rope but barely along
//     it, so per-point steps leave a shift along the rope; a rigid motion of a curved rope is
//     pinned by every bend. The regulariser does not change under it. It renders the rope
//     rigid_sigma_scale times wider, so that a rope a few pixels away still pulls. Steps go along the
//     normalised gradient of the best parameters so far: after an improvement the step grows by
//     rigid_step_growth, after a rise it is multiplied by step_decay from the best point; it
//     stops below min_step_px.
//  2. per point: Adam with the step shrunk whenever the loss rises and the lowest-loss state
//     kept, on the 65 points (pixels), the image loss plus the chain regulariser; it stops at
//     max_iterations, when the step is below min_step_px, or when the loss has stopped improving
//     (tolerance over patience).
// Colour model: each stage fits it (M step from the render, EM; ImageLoss::fitModel) every
// model_refresh evaluations, to the best state so far, and scores that state again under the new
// model so that the comparisons that follow are under one model; in between, each pixel's target
// P_new is computed once (TargetCache). With model_refresh 1 every evaluation fits its own.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "rope_estimator_cpp/chain_regularizer.h"
#include "rope_estimator_cpp/image_loss.h"

namespace rope_estimator_cpp {

/// The image loss as the refiner uses it: summed over a band of 3 sigma (P < 1.3e-4 beyond it),
/// a third of the pixels of the loss's default 8 sigma; its colour model is fitted over
/// RopeRefinerOptions::fit_radius_sigmas.
inline ImageLossOptions refinerLossOptions() {
  ImageLossOptions options;
  options.radius_sigmas = 3.0;
  return options;
}

struct RopeRefinerOptions {
  ImageLossOptions loss = refinerLossOptions();
  /// Each stage fits the colour model (M step from the render, EM) to its state every this many
  /// loss evaluations and holds it in between, each pixel's target computed once per model
  /// (1: every evaluation, as ImageLoss::evaluate).
  int model_refresh = 8;
  /// The colour model is fitted to the pixels within this many sigma of the rope (the band the
  /// loss is summed over is loss.radius_sigmas).
  double fit_radius_sigmas = 4.0;
  int rigid_iterations = 12;      ///< stage 1 loss evaluations at most (0: no stage 1)
  double rigid_step_px = 1.0;     ///< stage 1's first step, pixels (translation and arc)
  double rigid_step_growth = 1.5; ///< stage 1's step grows by this after each improvement
  double rigid_sigma_scale = 1.5; ///< stage 1 renders with this times loss.sigma_px (reach)
  ChainRegularizerOptions regularizer;
  int max_iterations = 40;
  double step_px = 0.5;          ///< Adam's first step size, pixels
  double step_decay = 0.5;       ///< the step is multiplied by this whenever the loss rises
  double min_step_px = 0.02;     ///< stop once the step has shrunk below this
  int min_iterations = 5;        ///< never stop before this many
  /// Stop when the total loss has improved by less than this fraction of its magnitude over the
  /// last `patience` iterations.
  double tolerance = 1e-4;
  int patience = 5;
};

struct RopeRefinerResult {
  PixelPoints points;                ///< refined, pixels
  std::vector<double> loss;          ///< image loss + regulariser, per iteration (before the step)
  std::vector<double> image_loss;    ///< image loss alone, per iteration
  int rigid_iterations = 0;          ///< stage 1 steps taken (its losses, with the wider render, lead `loss`)
  int iterations = 0;                ///< stage 2 steps taken
  Eigen::VectorXd confidence;        ///< per point in [0, 1]: mean P_new under its segments
};

class RopeRefiner {
 public:
  explicit RopeRefiner(const RopeRefinerOptions& options = RopeRefinerOptions());
  const RopeRefinerOptions& options() const { return options_; }

  /// Refines `initial` (at least 2 ordered points, pixels) against `rgb`. Throws
  /// std::invalid_argument for a non-finite or degenerate rope or a bad image.
  RopeRefinerResult refine(const cv::Mat& rgb, const PixelPoints& initial) const;

 private:
  /// Stage 1 from `initial`: the best rigid placement; appends its losses to `result`.
  PixelPoints rigidAlign(const cv::Mat& rgb32, const PixelPoints& initial,
                         const ChainRegularizer& regularizer, TargetCache* cache,
                         RopeRefinerResult* result) const;

  RopeRefinerOptions options_;
  ImageLoss loss_;
  ImageLoss rigid_loss_;  ///< loss_ with sigma_px * rigid_sigma_scale
  ImageLoss fit_loss_, rigid_fit_loss_;  ///< the same with fit_radius_sigmas (colour fits)
};

}  // namespace rope_estimator_cpp
