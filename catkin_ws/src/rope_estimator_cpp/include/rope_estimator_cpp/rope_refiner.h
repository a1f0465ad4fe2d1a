// Real-time refinement of a rope state against one image, in three stages:
//  1. rigid pre-alignment (rigid_iterations): the whole chain moved and turned about its
//     centroid, three parameters (translation in pixels, and the turn as the arc it makes at the
//     chain's radius of gyration, in pixels). The image decides across the rope but barely along
//     it, so per-point steps leave a shift along the rope; a rigid motion of a curved rope is
//     pinned by every bend. The regulariser does not change under it. It renders the rope
//     rigid_sigma_scale times wider, so that a rope a few pixels away still pulls. Steps go along
//     the normalised gradient of the best parameters so far: after an improvement the step grows by
//     rigid_step_growth, after a rise it is multiplied by step_decay from the best point; it
//     stops below min_step_px.
//  2. slide (slide_px > 0): every point moved the same arc length s along the chain's own curve
//     (beyond an end, along the end segment's direction), s on a grid of slide_step_px up to
//     slide_px each way, the lowest loss kept. Along a curved rope neither the rigid stage nor
//     the per-point steps move the points (the image pulls across the rope, and lengthwise only at
//     its two ends), so a chain that sits on the rope shifted along it stays so; the shift is what
//     the end that overhangs onto the table and the end that leaves rope uncovered measure.
//  3. per point: Adam with the step shrunk whenever the loss rises and the lowest-loss state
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
  int rigid_iterations = 12;       ///< stage 1 loss evaluations at most (0: no stage 1)
  double rigid_step_px = 1.0;      ///< stage 1's first step, pixels (translation and arc)
  double rigid_step_growth = 1.5;  ///< stage 1's step grows by this after each improvement
  double rigid_sigma_scale = 1.5;  ///< stage 1 renders with this times loss.sigma_px (reach)
  double slide_px = 0.0;       ///< stage 2's largest shift along the chain each way (0: no stage 2)
  double slide_step_px = 1.0;  ///< stage 2's grid
  ChainRegularizerOptions regularizer;
  int max_iterations = 40;
  double step_px = 0.5;       ///< Adam's first step size, pixels
  double step_decay = 0.5;    ///< the step is multiplied by this whenever the loss rises
  double min_step_px = 0.02;  ///< stop once the step has shrunk below this
  int min_iterations = 5;     ///< never stop before this many
  /// Stop when the total loss has improved by less than this fraction of its magnitude over the
  /// last `patience` iterations.
  double tolerance = 1e-4;
  int patience = 5;
};

struct RopeRefinerResult {
  PixelPoints points;              ///< refined, pixels
  std::vector<double> loss;        ///< image loss + regulariser, per iteration (before the step)
  std::vector<double> image_loss;  ///< image loss alone, per iteration
  int rigid_iterations =
      0;                  ///< stage 1 steps taken (its losses, with the wider render, lead `loss`)
  double slide_px = 0.0;  ///< stage 2's shift along the chain (pixels; + toward the last point)
  int iterations = 0;     ///< stage 3 steps taken
  Eigen::VectorXd confidence;  ///< per point in [0, 1]: mean P_new under its segments
};

/// Refinements of one image from several starts (say the perception network's estimate and the
/// last refined state), and the one the image explains best.
struct CandidateRefinement {
  std::vector<RopeRefinerResult> results;  ///< one per start, in the order given
  std::vector<double> score;               ///< RopeRefiner::crossScore of the refined states
  int best = 0;                            ///< index of the lowest score
};

class RopeRefiner {
 public:
  explicit RopeRefiner(const RopeRefinerOptions& options = RopeRefinerOptions());
  const RopeRefinerOptions& options() const { return options_; }

  /// Refines `initial` (at least 2 ordered points, pixels) against `rgb`. Throws
  /// std::invalid_argument for a non-finite or degenerate rope or a bad image.
  RopeRefinerResult refine(const cv::Mat& rgb, const PixelPoints& initial) const;

  /// Refines each start against `rgb` and picks the refined state with the lowest crossScore.
  /// Throws std::invalid_argument for no start or for the reasons `refine` does.
  CandidateRefinement refineCandidates(const cv::Mat& rgb,
                                       const std::vector<PixelPoints>& initials) const;

  /// Scores rope states against one image on an equal footing: each state's image loss plus its
  /// chain regulariser, averaged over the colour models fitted to every one of the states. Each
  /// refinement's own losses are under a model fitted to its own state, and a state off the rope
  /// gets a model that separates little, whose losses are all near 0; scored under the model of a
  /// state on the rope, the state off it pays for every background pixel it covers.
  std::vector<double> crossScore(const cv::Mat& rgb, const std::vector<PixelPoints>& states) const;

 private:
  /// Stage 1 from `initial`: the best rigid placement; appends its losses to `result`.
  PixelPoints rigidAlign(const cv::Mat& rgb32, const PixelPoints& initial,
                         const ChainRegularizer& regularizer, TargetCache* cache,
                         RopeRefinerResult* result) const;
  /// Stage 2 from `x`: the best shift along the chain; sets result->slide_px.
  PixelPoints slideAlong(const cv::Mat& rgb32, const PixelPoints& x, TargetCache* cache,
                         RopeRefinerResult* result) const;

  RopeRefinerOptions options_;
  ImageLoss loss_;
  ImageLoss rigid_loss_;                 ///< loss_ with sigma_px * rigid_sigma_scale
  ImageLoss fit_loss_, rigid_fit_loss_;  ///< the same with fit_radius_sigmas (colour fits)
};

}  // namespace rope_estimator_cpp
