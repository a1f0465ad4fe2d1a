#include "rope_estimator_cpp/scaled_refiner.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <functional>
#include <queue>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "rope_common/rope_geometry.h"

namespace rope_estimator_cpp {

namespace {

constexpr int kWidthSamples = 32;
constexpr int kMinFound = 8;
constexpr double kProfileStepPx = 0.5;
constexpr double kMeasureSidePx = 320.0;
constexpr double kMinMeasuredWidthPx = 3.0;

// Per pixel, computed when first asked for: the rope responsibility under one colour model, and
// the colour's projection on the line from the background's mean colour (0) to the rope's (1).
class PixelClasses {
 public:
  PixelClasses(const cv::Mat& rgb32, const TwoClusterColorModel& model)
      : rgb32_(rgb32),
        model_(model),
        background_(model.background().mean),
        contrast_(model.rope().mean - model.background().mean),
        value_(rgb32.total(), {-1.0f, 0.0f}) {}
  /// {responsibility, share}; responsibility -1 outside the image.
  std::array<float, 2> at(int col, int row) {
    if (col < 0 || row < 0 || col >= rgb32_.cols || row >= rgb32_.rows) return {-1.0f, 0.0f};
    std::array<float, 2>& v = value_[static_cast<std::size_t>(row) * rgb32_.cols + col];
    if (v[0] < 0.0f) {
      const cv::Vec3f c = rgb32_.at<cv::Vec3f>(row, col);
      const Eigen::Vector3d colour(c[0], c[1], c[2]);
      const double norm2 = contrast_.squaredNorm();
      v[0] = static_cast<float>(model_.ropeResponsibility(colour));
      v[1] = norm2 > 0.0 ? static_cast<float>((colour - background_).dot(contrast_) / norm2) : 0.0f;
    }
    return v;
  }

 private:
  const cv::Mat& rgb32_;
  const TwoClusterColorModel& model_;
  Eigen::Vector3d background_, contrast_;
  std::vector<std::array<float, 2>> value_;
};

struct Run {
  double centre = 0.0, length = 0.0;  // along the line, pixels
  bool valid = false;
};

// The rope-coloured run (responsibility above 1/2) nearest to t = 0 on the line c + t d,
// |t| <= reach; invalid when none or when it reaches an end of the line or the image's border.
// Its length is the rope's share of each colour (the projection over the run's upper quartile,
// clamped to [0, 1]) integrated over the run and 1.5 px either side, so that a pixel half covered
// by an anti-aliased or blurred edge counts half.
Run nearestRun(PixelClasses& classes, const Eigen::Vector2d& c, const Eigen::Vector2d& d,
               double reach) {
  const int n = static_cast<int>(std::floor(reach / kProfileStepPx));
  std::vector<int> rope(2 * n + 1);  // 1 rope, 0 background, -1 outside the image
  std::vector<double> share(2 * n + 1);
  for (int i = -n; i <= n; ++i) {
    const Eigen::Vector2d p = c + (i * kProfileStepPx) * d;
    const std::array<float, 2> v =
        classes.at(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
    rope[i + n] = v[0] < 0.0f ? -1 : (v[0] > 0.5f ? 1 : 0);
    share[i + n] = v[1];
  }
  constexpr int kEdge = 3;  // samples, 1.5 px
  Run best;
  double best_gap = INFINITY;
  for (int a = 0; a <= 2 * n;) {
    if (rope[a] != 1) {
      ++a;
      continue;
    }
    int b = a;
    while (b + 1 <= 2 * n && rope[b + 1] == 1) ++b;
    const double ta = (a - n) * kProfileStepPx, tb = (b - n) * kProfileStepPx;
    const double gap = ta > 0.0 ? ta : (tb < 0.0 ? -tb : 0.0);
    if (gap < best_gap) {
      best_gap = gap;
      best.centre = 0.5 * (ta + tb);
      // The rope's own colour: the run's upper quartile (the cluster's mean mixes in the edges).
      std::vector<double> inside(share.begin() + a, share.begin() + b + 1);
      std::nth_element(inside.begin(), inside.begin() + (3 * inside.size()) / 4, inside.end());
      const double full = std::max(1e-6, inside[(3 * inside.size()) / 4]);
      best.length = 0.0;
      for (int i = std::max(0, a - kEdge); i <= std::min(2 * n, b + kEdge); ++i)
        best.length += std::clamp(share[i] / full, 0.0, 1.0) * kProfileStepPx;
      best.valid = a > 0 && b < 2 * n && rope[a - 1] == 0 && rope[b + 1] == 0;
    }
    a = b + 1;
  }
  return best;
}

WidthMeasurement measureOnce(const cv::Mat& rgb32, const PixelPoints& chain, double reach) {
  const TwoClusterColorModel model = fitAroundChain(rgb32, chain, reach);
  PixelClasses classes(rgb32, model);
  const rope_common::Polyline samples =
      rope_common::resamplePolyline(rope_common::Polyline(chain), kWidthSamples + 2);
  WidthMeasurement out;
  out.search_px = reach;
  out.model = model;
  std::vector<double> widths;
  for (int i = 1; i <= kWidthSamples; ++i) {
    const Eigen::Vector2d c(samples(i, 0), samples(i, 1));
    Eigen::Vector2d tangent(samples(i + 1, 0) - samples(i - 1, 0),
                            samples(i + 1, 1) - samples(i - 1, 1));
    if (!(tangent.norm() > 0.0)) continue;
    tangent.normalize();
    const Eigen::Vector2d normal(-tangent.y(), tangent.x());
    ++out.samples;
    const Run across = nearestRun(classes, c, normal, reach);
    if (!across.valid) continue;
    double width = across.length;
    for (const double degrees : {-25.0, 25.0}) {
      const double a = degrees * M_PI / 180.0;
      const Eigen::Vector2d d = std::cos(a) * normal + std::sin(a) * tangent;
      const Run run = nearestRun(classes, c, d, reach);
      // The same stretch of rope seen at an angle: about where the normal found it.
      if (run.valid &&
          std::abs(run.centre * std::cos(a) - across.centre) < std::max(3.0, 0.5 * across.length))
        width = std::min(width, run.length);
    }
    widths.push_back(width);
  }
  out.found = static_cast<int>(widths.size());
  if (!widths.empty()) {
    std::nth_element(widths.begin(), widths.begin() + widths.size() / 2, widths.end());
    out.width_px = widths[widths.size() / 2];
  }
  return out;
}

// Each point of `chain` moved across the chain to the middle of the rope-coloured run it lies on
// or next to (nearestRun along the normal, within one width), where that run is 0.6-1.6 widths
// long (not a crossing, a blob or the gap to another rope); the shifts smoothed over three
// neighbours, so that one noisy run does not kink the chain.
PixelPoints centredOnRope(const cv::Mat& rgb32, const PixelPoints& chain,
                          const TwoClusterColorModel& model, double width_px) {
  PixelClasses classes(rgb32, model);
  const Eigen::Index n = chain.rows();
  Eigen::VectorXd shift = Eigen::VectorXd::Zero(n);
  std::vector<bool> found(static_cast<std::size_t>(n), false);
  PixelPoints normals = PixelPoints::Zero(n, 2);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::RowVector2d tangent =
        chain.row(std::min(i + 1, n - 1)) - chain.row(std::max<Eigen::Index>(i - 1, 0));
    if (!(tangent.norm() > 0.0)) continue;
    normals.row(i) << -tangent.y() / tangent.norm(), tangent.x() / tangent.norm();
    const Run run = nearestRun(classes, Eigen::Vector2d(chain(i, 0), chain(i, 1)),
                               Eigen::Vector2d(normals(i, 0), normals(i, 1)), 1.5 * width_px);
    if (run.valid && run.length > 0.6 * width_px && run.length < 1.6 * width_px &&
        std::abs(run.centre) < width_px) {
      shift[i] = run.centre;
      found[static_cast<std::size_t>(i)] = true;
    }
  }
  PixelPoints out = chain;
  for (Eigen::Index i = 0; i < n; ++i) {
    double sum = 0.0;
    int count = 0;
    for (Eigen::Index j = std::max<Eigen::Index>(i - 1, 0); j <= std::min(i + 1, n - 1); ++j)
      if (found[static_cast<std::size_t>(j)]) {
        sum += shift[j];
        ++count;
      }
    if (count > 0 && found[static_cast<std::size_t>(i)])
      out.row(i) += (sum / count) * normals.row(i);
  }
  return out;
}

double levelFactor(int level) {
  if (level < 0)
    throw std::invalid_argument("pyramid level is " + std::to_string(level) + ", expected >= 0");
  return std::ldexp(1.0, level);
}

// Milliseconds since `t0`, and `t0` reset to now.
double lap(std::chrono::steady_clock::time_point* t0) {
  const auto now = std::chrono::steady_clock::now();
  const double ms = std::chrono::duration<double, std::milli>(now - *t0).count();
  *t0 = now;
  return ms;
}

double chainLength(const PixelPoints& x) {
  double length = 0.0;
  for (Eigen::Index i = 1; i < x.rows(); ++i) length += (x.row(i) - x.row(i - 1)).norm();
  return length;
}

// The least-cost 8-connected path from pixel a to pixel b within the box [x0, x1] x [y0, y1];
// cost(x, y) is asked for only where the search goes (Dijkstra stops at b, so it goes little
// beyond the rope when a cheap path along the rope joins a and b).
std::vector<cv::Point> leastCostPath(const std::function<float(int, int)>& cost, cv::Point a,
                                     cv::Point b, int x0, int y0, int x1, int y1) {
  const int w = x1 - x0 + 1, h = y1 - y0 + 1;
  std::vector<double> dist(static_cast<std::size_t>(w) * h, INFINITY);
  std::vector<int> parent(dist.size(), -1);
  auto index = [&](int x, int y) { return (y - y0) * w + (x - x0); };
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  dist[index(a.x, a.y)] = 0.0;
  open.push({0.0, index(a.x, a.y)});
  const int target = index(b.x, b.y);
  while (!open.empty()) {
    const auto [d, i] = open.top();
    open.pop();
    if (d > dist[i]) continue;
    if (i == target) break;
    const int x = x0 + i % w, y = y0 + i / w;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int nx = x + dx, ny = y + dy;
        if ((dx == 0 && dy == 0) || nx < x0 || ny < y0 || nx > x1 || ny > y1) continue;
        const double step = (dx != 0 && dy != 0) ? M_SQRT2 : 1.0;
        const double nd = d + step * 0.5 * (cost(x, y) + cost(nx, ny));
        const int j = index(nx, ny);
        if (nd < dist[j]) {
          dist[j] = nd;
          parent[j] = i;
          open.push({nd, j});
        }
      }
  }
  std::vector<cv::Point> path;
  for (int i = target; i >= 0; i = parent[i]) path.emplace_back(x0 + i % w, y0 + i / w);
  std::reverse(path.begin(), path.end());
  return path;
}

}  // namespace

TwoClusterColorModel fitAroundChain(const cv::Mat& rgb, const PixelPoints& chain, double reach_px) {
  if (!(reach_px > 0.0))
    throw std::invalid_argument("reach_px is " + std::to_string(reach_px) + ", expected > 0");
  ImageLossOptions fit_options;
  fit_options.sigma_px = reach_px / 4.0;
  fit_options.radius_sigmas = 4.0;
  fit_options.em_iterations = 3;
  return ImageLoss(fit_options).fitModel(rgb, chain);
}

PixelPoints ropePath(const cv::Mat& rgb, const PixelPoints& points,
                     const TwoClusterColorModel& model, double half_width_px, double margin_px) {
  if (points.rows() < 2 || !points.allFinite())
    throw std::invalid_argument("a rope path needs at least 2 finite points");
  if (!(half_width_px >= 0.0))
    throw std::invalid_argument("half_width_px is " + std::to_string(half_width_px) +
                                ", expected >= 0");
  const cv::Mat rgb32 = toFloatRgb(rgb);
  auto clampX = [&](double x) {
    return std::clamp(static_cast<int>(std::lround(x)), 0, rgb32.cols - 1);
  };
  auto clampY = [&](double y) {
    return std::clamp(static_cast<int>(std::lround(y)), 0, rgb32.rows - 1);
  };
  // Per pixel, when first asked for: the background share 1 - P_new, and the cost
  // 0.02 + background^2, plus with a half width up to 0.1 more toward the rope's edges (a quarter
  // of it for each of the four pixels 3/4 of the half width away, up, down, left and right, that
  // is background), so that the path keeps to the rope's middle instead of hugging the inside of
  // every bend.
  cv::Mat background(rgb32.rows, rgb32.cols, CV_32FC1, cv::Scalar(-1.0f));
  cv::Mat cost(rgb32.rows, rgb32.cols, CV_32FC1, cv::Scalar(-1.0f));
  auto backgroundAt = [&](int x, int y) -> float {
    if (x < 0 || y < 0 || x >= rgb32.cols || y >= rgb32.rows) return 1.0f;
    float& b = background.at<float>(y, x);
    if (b < 0.0f) {
      const cv::Vec3f v = rgb32.at<cv::Vec3f>(y, x);
      b = static_cast<float>(1.0 - model.ropeResponsibility(Eigen::Vector3d(v[0], v[1], v[2])));
    }
    return b;
  };
  const int probe = static_cast<int>(std::lround(0.75 * half_width_px));
  auto costAt = [&](int x, int y) -> float {
    float& c = cost.at<float>(y, x);
    if (c < 0.0f) {
      const float b = backgroundAt(x, y);
      c = 0.02f + b * b;
      if (probe > 0 && b < 0.5f)
        for (const auto& [dx, dy] : {std::pair{probe, 0}, {-probe, 0}, {0, probe}, {0, -probe}})
          if (backgroundAt(x + dx, y + dy) >= 0.5f) c += 0.025f;
    }
    return c;
  };
  std::vector<cv::Rect> boxes;
  for (Eigen::Index k = 0; k + 1 < points.rows(); ++k) {
    const Eigen::RowVector2d p = points.row(k), q = points.row(k + 1);
    const double grow = (q - p).norm() + margin_px;
    const int x0 = clampX(std::min(p.x(), q.x()) - grow);
    const int x1 = clampX(std::max(p.x(), q.x()) + grow);
    const int y0 = clampY(std::min(p.y(), q.y()) - grow);
    const int y1 = clampY(std::max(p.y(), q.y()) + grow);
    boxes.emplace_back(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  }
  std::vector<Eigen::RowVector2d> out;
  out.push_back(points.row(0));
  for (Eigen::Index k = 0; k + 1 < points.rows(); ++k) {
    const Eigen::RowVector2d p = points.row(k), q = points.row(k + 1);
    const cv::Rect& box = boxes[static_cast<std::size_t>(k)];
    const std::vector<cv::Point> path = leastCostPath(
        costAt, cv::Point(clampX(p.x()), clampY(p.y())), cv::Point(clampX(q.x()), clampY(q.y())),
        box.x, box.y, box.x + box.width - 1, box.y + box.height - 1);
    for (std::size_t i = 1; i + 1 < path.size(); ++i) out.emplace_back(path[i].x, path[i].y);
    out.push_back(q);
  }
  PixelPoints result(static_cast<Eigen::Index>(out.size()), 2);
  for (std::size_t i = 0; i < out.size(); ++i) result.row(static_cast<Eigen::Index>(i)) = out[i];
  return result;
}

WidthMeasurement measureRopeWidth(const cv::Mat& rgb, const PixelPoints& chain, double search_px) {
  if (chain.rows() < 2 || !chain.allFinite())
    throw std::invalid_argument(
        "the chain to measure the rope's width along needs at least 2 "
        "finite points");
  if (!(search_px >= 0.0))
    throw std::invalid_argument("search_px is " + std::to_string(search_px) + ", expected >= 0");
  const cv::Mat rgb32 = toFloatRgb(rgb);
  double reach =
      search_px > 0.0 ? search_px : std::max(12.0, 0.05 * std::hypot(rgb32.cols, rgb32.rows));
  WidthMeasurement m;
  for (int attempt = 0; attempt < 3; ++attempt) {
    m = measureOnce(rgb32, chain, reach);
    // A rope wider than about half the band leaves too little background to fit: look farther.
    if (search_px > 0.0 || (m.found >= kMinFound && m.width_px <= 0.5 * reach)) break;
    reach *= 2.0;
  }
  if (m.found < kMinFound)
    throw std::invalid_argument("cannot measure the rope's width: " + std::to_string(m.found) +
                                " of " + std::to_string(m.samples) +
                                " samples found a rope-coloured run across the chain within " +
                                std::to_string(m.search_px) + " px (give the width instead)");
  return m;
}

PixelPoints toLevel(const PixelPoints& points, int level) { return points / levelFactor(level); }

PixelPoints fromLevel(const PixelPoints& points, int level) { return points * levelFactor(level); }

RopeRefinerOptions scaledOptions(const RopeRefinerOptions& options, double factor, int level) {
  if (!(factor > 0.0) || !std::isfinite(factor))
    throw std::invalid_argument("scale factor is " + std::to_string(factor) + ", expected > 0");
  RopeRefinerOptions out = options;
  if (factor == 1.0 && level == 0) return out;
  out.loss.sigma_px *= factor;
  out.rigid_step_px *= factor;
  out.slide_px *= factor;
  out.slide_step_px *= factor;
  out.step_px *= factor;
  out.min_step_px *= factor;
  const double f2 = factor * factor;
  out.regularizer.length_weight *= f2;
  out.regularizer.bending_weight *= f2;
  out.regularizer.rope_length_weight *= f2;
  out.regularizer.smooth_weight *= f2;
  out.regularizer.wiggle_weight *= f2;
  out.regularizer.rope_length_px /= levelFactor(level);
  return out;
}

ScaledRefiner::ScaledRefiner(const RopeRefinerOptions& options, const ScaleOptions& scale)
    : options_(options), scale_(scale) {
  if (!(scale.width_px >= 0.0))
    throw std::invalid_argument("width_px is " + std::to_string(scale.width_px) +
                                ", expected >= 0 (0: measured)");
  if (!(scale.tuned_width_px > 0.0))
    throw std::invalid_argument("tuned_width_px is " + std::to_string(scale.tuned_width_px) +
                                ", expected > 0");
  if (!(scale.min_scale >= 0.0))
    throw std::invalid_argument("min_scale is " + std::to_string(scale.min_scale) +
                                ", expected >= 0");
  if (!(scale.level_width_px >= 0.0))
    throw std::invalid_argument("level_width_px is " + std::to_string(scale.level_width_px) +
                                ", expected >= 0");
  if (scale.finish_iterations < 0)
    throw std::invalid_argument("finish_iterations is " + std::to_string(scale.finish_iterations) +
                                ", expected >= 0");
  if (!(scale.finish_sigma > 0.0))
    throw std::invalid_argument("finish_sigma is " + std::to_string(scale.finish_sigma) +
                                ", expected > 0");
  if (!(scale.finish_step > 0.0))
    throw std::invalid_argument("finish_step is " + std::to_string(scale.finish_step) +
                                ", expected > 0");
  if (!(scale.wiggle_weight >= 0.0))
    throw std::invalid_argument("wiggle_weight is " + std::to_string(scale.wiggle_weight) +
                                ", expected >= 0");
  if (!(scale.smooth_weight >= 0.0))
    throw std::invalid_argument("smooth_weight is " + std::to_string(scale.smooth_weight) +
                                ", expected >= 0");
  if (!(scale.min_bend_radius_widths >= 0.0))
    throw std::invalid_argument("min_bend_radius_widths is " +
                                std::to_string(scale.min_bend_radius_widths) + ", expected >= 0");
}

ScaledRefinerResult ScaledRefiner::refine(const cv::Mat& rgb, const PixelPoints& initial) const {
  if (initial.rows() < 2 || !initial.allFinite())
    throw std::invalid_argument("initial rope needs at least 2 finite points");
  auto clock = std::chrono::steady_clock::now();
  ScaledRefinerResult out;
  out.width_measured = !(scale_.width_px > 0.0);
  const bool sparse = scale_.follow_rope && initial.rows() < rope_common::kNumRopePoints;
  TwoClusterColorModel model;
  const PixelPoints chord = initial.rows() == rope_common::kNumRopePoints
                                ? initial
                                : PixelPoints(rope_common::resamplePolyline(
                                      rope_common::Polyline(initial), rope_common::kNumRopePoints));
  // The pyramid, built as far as it is needed.
  std::vector<cv::Mat> pyramid{rgb};
  auto level = [&](int k) -> const cv::Mat& {
    while (static_cast<int>(pyramid.size()) <= k) {
      cv::Mat half;
      cv::pyrDown(pyramid.back(), half);
      pyramid.push_back(half);
    }
    return pyramid[k];
  };
  if (out.width_measured) {
    // Measured on the level where the image's longer side is 320-640 px (a quarter of the pixels
    // of a VGA image's), again at full resolution when the rope is thinner than 3 px there.
    int m = std::max(
        0, static_cast<int>(std::floor(std::log2(std::max(rgb.cols, rgb.rows) / kMeasureSidePx))));
    const double search = scale_.search_px / levelFactor(m);
    try {
      WidthMeasurement measured = measureRopeWidth(level(m), toLevel(chord, m), search);
      if (m > 0 && measured.width_px < kMinMeasuredWidthPx) {
        m = 0;
        measured = measureRopeWidth(rgb, chord, scale_.search_px);
      }
      out.width_px = measured.width_px * levelFactor(m);
      model = measured.model;
    } catch (const std::invalid_argument&) {
      // No rope-coloured run across the start (a start far off the rope): the values as given.
      out.width_px = 0.0;
      out.width_measured = false;
      if (sparse) model = fitAroundChain(rgb, chord, 12.0);
    }
  } else {
    out.width_px = scale_.width_px;
    if (sparse) model = fitAroundChain(rgb, chord, std::max(12.0, 4.0 * out.width_px));
  }
  out.scale = out.width_px / scale_.tuned_width_px;
  if (out.scale < std::max(1.0, scale_.min_scale)) out.scale = 1.0;
  const double level_width =
      scale_.level_width_px > 0.0 ? scale_.level_width_px : scale_.tuned_width_px;
  out.level =
      std::max(0, static_cast<int>(std::floor(std::log2(out.width_px / level_width) + 1e-9)));
  out.width_ms = lap(&clock);
  // The working level's image, and the 65-point start.
  const cv::Mat level_image = level(out.level);
  out.followed_rope = sparse;
  if (sparse)
    out.start = fromLevel(ropePath(level_image, toLevel(initial, out.level), model,
                                   0.5 * out.width_px / levelFactor(out.level)),
                          out.level);
  else
    out.start = chord;
  if (out.start.rows() != rope_common::kNumRopePoints)
    out.start = rope_common::resamplePolyline(rope_common::Polyline(out.start),
                                              rope_common::kNumRopePoints);
  // The rope's middle: the image loss barely tells where across a rope much wider than its
  // render the chain lies, so a path along the rope's edge would stay there.
  if (sparse && out.scale > 1.0)  // a rope 6 px wide or more
    out.start = centredOnRope(toFloatRgb(rgb), out.start, model, out.width_px);
  RopeRefinerOptions base = options_;
  // A start joined along the rope lies on it: a rigid motion can only slide it off, toward other
  // ropes of the same colour nearby (those within the rigid stage's wider render pull it).
  if (out.followed_rope) base.rigid_iterations = 0;
  if (scale_.min_bend_radius_widths > 0.0 && out.scale > 1.0) {
    const double segment = chainLength(out.start) / static_cast<double>(out.start.rows() - 1);
    base.regularizer.max_bend_rad =
        std::min(options_.regularizer.max_bend_rad,
                 segment / (scale_.min_bend_radius_widths * out.width_px));
  }
  if (out.scale > 1.0) {
    base.regularizer.smooth_weight += scale_.smooth_weight;
    base.regularizer.wiggle_weight += scale_.wiggle_weight;
  }
  out.max_bend_rad = base.regularizer.max_bend_rad;
  const double rest = out.scale / levelFactor(out.level);
  out.start_ms = lap(&clock);
  if (out.level == 0) {
    out.refined = RopeRefiner(scaledOptions(base, rest)).refine(rgb, out.start);
    out.level_iterations = out.refined.iterations;
    out.level_ms = lap(&clock);
    return out;
  }
  const RopeRefinerResult coarse = RopeRefiner(scaledOptions(base, rest, out.level))
                                       .refine(level_image, toLevel(out.start, out.level));
  out.level_iterations = coarse.iterations;
  out.level_ms = lap(&clock);
  const PixelPoints up = fromLevel(coarse.points, out.level);
  if (scale_.finish_iterations == 0) {
    out.refined = coarse;
    out.refined.points = up;
    return out;
  }
  RopeRefinerOptions finish = scaledOptions(base, out.scale);
  finish.rigid_iterations = 0;
  finish.slide_px = 0.0;
  finish.max_iterations = scale_.finish_iterations;
  finish.min_iterations = std::min(finish.min_iterations, scale_.finish_iterations);
  finish.step_px *= scale_.finish_step;
  finish.loss.sigma_px *= scale_.finish_sigma;
  out.refined = RopeRefiner(finish).refine(rgb, up);
  out.finish_ms = lap(&clock);
  out.finish_iterations = out.refined.iterations;
  out.refined.loss.insert(out.refined.loss.begin(), coarse.loss.begin(), coarse.loss.end());
  out.refined.image_loss.insert(out.refined.image_loss.begin(), coarse.image_loss.begin(),
                                coarse.image_loss.end());
  out.refined.rigid_iterations = coarse.rigid_iterations;
  out.refined.slide_px = coarse.slide_px * levelFactor(out.level);
  out.refined.iterations += coarse.iterations;
  return out;
}

}  // namespace rope_estimator_cpp
