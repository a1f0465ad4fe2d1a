// Keeps a refined rope physical: near-equal segment lengths and bounded bending.
//   R = length_weight * sum_j (l_j / mean(l) - 1)^2
//     + bending_weight * sum_i max(0, cos(max_bend) - cos(theta_i))^2
// l_j the length of segment j, theta_i the turn at interior point i (0 = straight). The lengths
// are held equal to each other, not to a fixed length: the image decides how long the rope is
// (a coarse estimate's wiggles make it look longer than it is). Where the image says nothing (an
// occluded stretch, whose pixels the clipped loss ignores), R is what holds the points in place.
#pragma once

#include "rope_estimator_cpp/rope_renderer.h"

namespace rope_estimator_cpp {

struct ChainRegularizerOptions {
  double length_weight = 200.0;       ///< per unit squared relative length error
  double bending_weight = 200.0;      ///< per unit squared cosine beyond the bound
  double max_bend_rad = 1.0;          ///< turns up to this angle are free (57 degrees)
};

class ChainRegularizer {
 public:
  explicit ChainRegularizer(const ChainRegularizerOptions& options = ChainRegularizerOptions());
  /// R and adds dR/d(points) to `gradient`.
  double evaluate(const PixelPoints& points, PixelPoints* gradient) const;

 private:
  ChainRegularizerOptions options_;
};

}  // namespace rope_estimator_cpp
