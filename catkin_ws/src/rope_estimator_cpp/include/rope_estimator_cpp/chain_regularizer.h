// Keeps a refined rope physical: near-equal segment lengths and bounded bending.
//   R = length_weight * sum_j (l_j / mean(l) - 1)^2
//     + bending_weight * sum_i max(0, cos(max_bend) - cos(theta_i))^2
//     + rope_length_weight * (sum_j l_j / rope_length_px - 1)^2      (only with rope_length_px > 0)
//     + smooth_weight * sum_i (1 - cos(theta_i))                      (about theta_i^2 / 2)
//     + wiggle_weight * sum_i (phi_i - phi_{i+1})^2                   (phi_i the signed turn)
// l_j the length of segment j, theta_i the turn at interior point i (0 = straight). By default the
// lengths are held equal to each other, not to a fixed length: the image decides how long the
// rope is. When the rope's length is known (rope_length_px > 0) the last term holds the chain to
// it: in closed-loop trials the refined chains came out 8-9 % longer than the rope (points zigzag
// across its width and run past its ends), which put points centimetres off along the rope. Where
// the image says nothing (an occluded stretch, whose pixels the clipped loss ignores), R is what
// holds the points in place. The smoothness term (0 by default) is a discrete elastic energy on
// every turn: on a rope much wider than the render, where the image barely says where across the
// rope the chain lies, and at crossings, it keeps the chain straight where the image does not
// bend it. The wiggle term (0 by default) pays for changes of the signed turn from one joint to
// the next: a zigzag (turns alternating left and right) pays (2 phi)^2 a joint, a bend of
// constant curvature nothing, so it keeps chains from zigzagging without pulling bends straight.
#pragma once

#include "rope_estimator_cpp/rope_renderer.h"

namespace rope_estimator_cpp {

struct ChainRegularizerOptions {
  double length_weight = 200.0;       ///< per unit squared relative length error
  double bending_weight = 200.0;      ///< per unit squared cosine beyond the bound
  double max_bend_rad = 1.0;          ///< turns up to this angle are free (57 degrees)
  double rope_length_px = 0.0;        ///< the rope's known length in pixels (0: unknown)
  double rope_length_weight = 2.0e4;  ///< per unit squared relative error of the chain's length
  double smooth_weight = 0.0;         ///< per unit of 1 - cos(turn), every turn
  double wiggle_weight = 0.0;         ///< per squared radian of change between neighbouring turns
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
