// Refinement at any image scale. RopeRefinerOptions' pixel values (sigma, steps, shifts) are tuned
// on the simulator's 224 x 224 renders, where the rope is about ScaleOptions::tuned_width_px wide;
// on a photo the rope is often five to ten times wider, and the same values make a render far
// thinner than the rope, steps too short to cross it and a regulariser too weak to keep the chain
// smooth. ScaledRefiner works where the values were tuned instead:
//  1. the rope's width in pixels, given or measured (measureRopeWidth: the colour model fitted in
//     a band around the start, the rope-coloured run across the chain at samples along it; on the
//     pyramid level where the image's longer side is 320-640 px, at full resolution when the rope
//     is under 3 px wide there);
//  2. a start of fewer than 65 points joined along the rope (ropePath, on the working level),
//     resampled to 65 and, on a rope wider than tuned_width_px, each point moved across the chain
//     to the middle of the rope-coloured run it lies on (the image loss is nearly flat across a
//     rope much wider than the render: the far side's pixels count as covered once the render is
//     above about 0.01 there); such a start lies on the rope, so it is refined without the rigid
//     stage (whose wider render other ropes nearby pull);
//  3. the scale s = width / tuned_width_px (1 below min_scale); the pyramid level k = floor(log2
//  s), at which
//     the rope is between tuned_width_px and twice it wide (cv::pyrDown, each level half the
//     last); the refinement there with the values scaled by the rest, r = s / 2^k;
//  4. the points mapped back (toLevel / fromLevel: pyrDown keeps the even pixels, so a point at
//     u on level k is at 2^k u on level 0) and a finish at full resolution with the values scaled
//     by s: no rigid or slide stage, finish_iterations at most, the first step finish_step times
//     the scaled one.
// Scaled with a factor f: sigma, every step and shift in pixels by f; the known length by the
// level's size; the regulariser's weights by f^2. An image scaled by f scales the image term's
// gradient on a point by f (f^2 pixels, each pulling 1/f as hard) and the regulariser's by 1/f
// (its terms are relative lengths and angles), so that the refinement of an image scaled by f
// is the original's scaled by f. The bend bound follows the rope: with min_bend_radius_widths > 0
// a turn between segments of length l is free up to l / (min_bend_radius_widths * width) (a rope
// does not bend to a radius of a few widths without kinking), never more than max_bend_rad. On a
// rope wider than the render the image barely tells where across it the chain lies, and free
// turns of up to max_bend_rad (57 degrees) let the chain zigzag from edge to edge; there an
// elastic term on every turn (smooth_weight) keeps it straight where the image does not bend it,
// and carries it straight on through a crossing.
// At s = 1 (a rope under min_scale * tuned_width_px wide, the simulator's) a start of 65 points is
// refined as RopeRefiner refines it with the values as given, the same result bit for bit.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "rope_estimator_cpp/rope_refiner.h"

namespace rope_estimator_cpp {

struct ScaleOptions {
  double width_px = 0.0;        ///< the rope's width in the image's pixels (0: measured)
  double tuned_width_px = 4.0;  ///< the width RopeRefinerOptions' pixel values are tuned for
  /// Ropes narrower than this times tuned_width_px are refined with the values as given (s = 1):
  /// the simulator's real-domain renders measure up to 5.7 px on a rope 2.7 px wide (textures,
  /// shadows and distractors beside it widen the measurement), and the values fit them as they are.
  double min_scale = 1.5;
  /// The pyramid level is the coarsest at which the rope is at least this wide (0: as wide as
  /// tuned_width_px).
  double level_width_px = 0.0;
  int finish_iterations = 12;  ///< per-point iterations at full resolution after level k > 0
  double finish_step = 0.5;    ///< the finish's first step, times the scaled step_px
  /// The finish's render width, times the scaled sigma (see below: a narrower render centres).
  double finish_sigma = 0.5;
  /// > 0: the bend bound from the rope's width (see above) on ropes wider than tuned_width_px;
  /// 0: max_bend_rad as given.
  double min_bend_radius_widths = 3.0;
  /// Added to the regulariser's smooth_weight on ropes wider than tuned_width_px (then scaled
  /// with the other weights): the elastic term that keeps a chain on a wide rope straight.
  double smooth_weight = 200.0;
  /// Added to the regulariser's wiggle_weight likewise (zigzags pay, bends do not).
  double wiggle_weight = 0.0;
  /// How far from the start the width measurement looks, pixels (0: 5 % of the image's
  /// diagonal, at least 12); it looks twice as far when the rope it finds is wider than that.
  double search_px = 0.0;
  /// A start of fewer than 65 points (say a few clicked along the rope) is joined along the rope
  /// (ropePath, on the working level) instead of by straight segments, then resampled to 65.
  bool follow_rope = true;
};

/// The colour model of the pixels within `reach_px` of `chain` (EM from a render as wide as the
/// band, 3 rounds, the smaller cluster the rope): what the width measurement and the rope path
/// use.
TwoClusterColorModel fitAroundChain(const cv::Mat& rgb, const PixelPoints& chain, double reach_px);

/// A start through `points` (ordered, pixels of `rgb`) that follows the rope between them: between
/// each two consecutive points the 8-connected path of least cost over the pixels, a pixel costing
/// 0.02 + (1 - P_new)^2 under `model` (rope-coloured pixels almost nothing, background about 1),
/// and with half_width_px > 0 up to 0.1 more toward the rope's edges (0.025 for each of the four
/// pixels 3/4 of the half width away, up, down, left and right, that is background: the path keeps
/// to the rope's middle, not to the inside of its bends), searched in the box around the two
/// points widened by their distance and margin_px; each pixel's cost is computed only where the
/// search goes. Its pixel centres, the given points at the ends of
/// each piece, as one polyline. Where a rope loops between two points the path cuts across at the
/// crossing; where no rope joins them it runs straight.
PixelPoints ropePath(const cv::Mat& rgb, const PixelPoints& points,
                     const TwoClusterColorModel& model, double half_width_px = 0.0,
                     double margin_px = 8.0);

/// The rope's width in pixels and what the measurement saw.
struct WidthMeasurement {
  double width_px = 0.0;       ///< median over the samples that found the rope
  int samples = 0;             ///< samples along the chain
  int found = 0;               ///< of them, those with a rope-coloured run across the chain
  double search_px = 0.0;      ///< the reach used
  TwoClusterColorModel model;  ///< the colour model fitted within it
};

/// Measures the rope's width around `chain` (at least 2 points, pixels): the colour model fitted to
/// the pixels within search_px of the chain (EM from a render as wide as the band, the smaller
/// cluster the rope; 3 EM rounds), then at 32 samples along the chain the rope-coloured run
/// nearest to the chain on lines across it (the normal and 25 degrees either side; the shortest of
/// them, so that a chain that crosses the rope at an angle does not widen it), its length the
/// rope's share of each colour integrated across; runs that reach the end of the line are not
/// counted. Throws std::invalid_argument when fewer than 8 samples find the
/// rope (say the width instead).
WidthMeasurement measureRopeWidth(const cv::Mat& rgb, const PixelPoints& chain,
                                  double search_px = 0.0);

/// Points on pyramid level 0 as points on level k (cv::pyrDown k times) and back.
PixelPoints toLevel(const PixelPoints& points, int level);
PixelPoints fromLevel(const PixelPoints& points, int level);

/// `options` with every pixel value scaled by `factor` (regulariser weights by its square); the
/// known length is divided by 2^level as well.
RopeRefinerOptions scaledOptions(const RopeRefinerOptions& options, double factor, int level = 0);

struct ScaledRefinerResult {
  RopeRefinerResult refined;  ///< at full resolution; loss and image_loss: the level's, then
                              ///< the finish's (on another scale, so not comparable across)
  double width_px = 0.0;      ///< 0: measured as none (no rope across the start; scale 1)
  bool width_measured = false;
  double scale = 1.0;  ///< s
  int level = 0;       ///< k
  int level_iterations = 0;
  int finish_iterations = 0;
  double max_bend_rad = 0.0;   ///< the bend bound used
  PixelPoints start;           ///< the 65-point start, full resolution
  bool followed_rope = false;  ///< the start was joined along the rope
  /// Wall time of the stages, milliseconds: the width, the pyramid and the start, the working
  /// level's refinement, the finish.
  double width_ms = 0.0, start_ms = 0.0, level_ms = 0.0, finish_ms = 0.0;
};

class ScaledRefiner {
 public:
  explicit ScaledRefiner(const RopeRefinerOptions& options = RopeRefinerOptions(),
                         const ScaleOptions& scale = ScaleOptions());
  /// Refines `initial` (at least 2 ordered points, pixels; fewer than 65 are joined into 65, see
  /// follow_rope) against `rgb` (CV_8UC3). Throws
  /// std::invalid_argument for what RopeRefiner::refine throws for. A width that cannot be
  /// measured (no rope across the start) leaves the values as given (width_px 0, scale 1).
  ScaledRefinerResult refine(const cv::Mat& rgb, const PixelPoints& initial) const;

  const RopeRefinerOptions& options() const { return options_; }
  const ScaleOptions& scaleOptions() const { return scale_; }

 private:
  RopeRefinerOptions options_;
  ScaleOptions scale_;
};

}  // namespace rope_estimator_cpp
