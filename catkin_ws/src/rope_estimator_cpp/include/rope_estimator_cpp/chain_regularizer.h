// Keeps a refined rope physical: near-equal segment lengths and bounded bending.
//   R = length_weight * sum_j (l_j / mean(l) - 1)^2
//     + bending_weight * sum_i max(0, cos(max_bend) - cos(theta_i))^2
//     + rope_length_weight * (sum_j l_j / rope_length_px - 1)^2      (only with rope_length_px > 0)
// l_j the length of segment j, theta_i the turn at interior point i (0 = straight). By default the
// lengths are held equal to each other, not to a fixed length: the image decides how long the
// rope is. When the rope's length is known (rope_length_px > 0) the last term holds the chain to
// it: in closed-loop trials the refined chains came out 8-9 % longer than the rope (points zigzag
// across its width and run past its ends), which put points centimetres off along the rope. Where
// the image says nothing (an occluded stretch, whose pixels the clipped loss ignores), R is what
// holds the points in place.
#pragma once

#include "rope_estimator_cpp/rope_renderer.h"

namespace rope_estimator_cpp {

struct ChainRegularizerOptions {
  double length_weight = 200.0;       ///< per unit squared relative length error
  double bending_weight = 200.0;      ///< per unit squared cosine beyond the bound
  double max_bend_rad = 1.0;          ///< turns up to this angle are free (57 degrees)
  double rope_length_px = 0.0;        ///< the rope's known length in pixels (0: unknown)
  double rope_length_weight = 2.0e4;  ///< per unit squared relative error of the chain's length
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
