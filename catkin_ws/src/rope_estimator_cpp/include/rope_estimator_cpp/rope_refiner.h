// Real-time refinement of a rope state against one image: Adam on the 65 points (pixels), the
// image loss (EM re-run every iteration, its P_new the fixed target of that step) plus the chain
// regulariser. The step shrinks whenever the loss rises; it stops at max_iterations, when the step
// is below min_step_px, or when the loss has stopped improving (tolerance over patience).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "rope_estimator_cpp/chain_regularizer.h"
#include "rope_estimator_cpp/image_loss.h"

namespace rope_estimator_cpp {

struct RopeRefinerOptions {
  ImageLossOptions loss;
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
  int iterations = 0;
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
  RopeRefinerOptions options_;
  ImageLoss loss_;
};

}  // namespace rope_estimator_cpp
