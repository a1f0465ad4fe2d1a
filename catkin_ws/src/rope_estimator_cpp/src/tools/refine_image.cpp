// refine_image: refines a rope estimate against one image file with the self-supervised loss.
//   rosrun rope_estimator_cpp refine_image --image IMG (--init INIT.json | --init-points "X,Y X,Y
//   ...")... --out OUT.json
//       [--loss gmm|l2] [--iterations N] [--rigid-iterations N] [--rigid-sigma-scale S]
//       [--step PX] [--em-iterations N] [--bending-weight W] [--max-bend RAD] [--sigma PX]
//       [--model-refresh N] [--fit-radius-sigmas S] [--no-clip] [--fixed-iterations] [--repeat N]
//       [--keep-points] [--slide PX] [--rope-length-px PX [--rope-length-weight W]]
//       [--scale auto|off] [--width-px PX] [--level-width PX] [--finish-iterations N]
//       [--min-bend-radius WIDTHS] [--smooth-weight W] [--straight-start]
// Scale (ScaledRefiner): with --scale auto (the default) the rope's width is measured around the
// start (or given by --width-px) and the refinement runs on the pyramid level where the rope is
// 4-8 px wide (--level-width: other than 4), then finishes at full resolution
// (--finish-iterations); the pixel values of the other flags (--sigma, --step, --slide,
// --rope-length-px) are then those of a rope 4 px wide, scaled with the rope, as are the
// regulariser's weights. A rope under 6 px wide (the simulator's 224 x 224 renders) is refined
// with the values as given. On a wider rope, turns between segments are free up to the segment's
// length over --min-bend-radius rope widths (default 2; 0: --max-bend alone) and every turn pays
// --smooth-weight (at the 4 px scale). A start of fewer than 65 points is joined along the rope
// (a least-cost path through rope-coloured pixels; --straight-start: straight segments),
// resampled to 65, moved to the middle of the rope and refined without the rigid stage. --scale
// off: the values are the image's pixels, no pyramid, straight segments (as refiner_node refines).
// --slide PX: the refiner's slide stage, shifts along the chain of up to PX each way (0: none).
// --repeat N refines N times (the same result each time) and reports the median wall time as
// wall_ms (a warm refiner, as in refiner_node) and the first as wall_ms_first.
// INIT.json: {"points_px": [[x, y], ...]}, two or more ordered points in the image's pixels,
// resampled to 65 points along their polyline (with --keep-points: exactly 65 points, refined as
// given, as refiner_node refines a state; perception's points are not equally spaced).
// --init-points "X,Y X,Y ...": the same start on the command line, two or more points in pixels
// separated by spaces. Starts from both flags are candidates in the order given. OUT.json:
// {"points_px": 65 points, "loss": [per iteration], "final_loss", "image_loss": [...],
// "iterations": n, "wall_ms": ..., "confidence": [65], "width_px", "width_measured", "scale",
// "pyramid_level", "max_bend_rad"}. With several starts, each start is refined and the refined
// state with the lowest cross score (RopeRefiner::crossScore, at full resolution with the first
// start's scale) is written as above, plus "best" (its index, in the order of the flags), "score"
// (one per start) and "candidates" (each start's points_px, loss and iterations); wall_ms then
// times the whole choice.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "rope_common/rope_geometry.h"
#include "rope_estimator_cpp/rope_refiner.h"
#include "rope_estimator_cpp/scaled_refiner.h"

namespace {

int fail(const std::string& message, int code = 1) {
  std::cerr << "refine_image: " << message << "\n";
  return code;
}

nlohmann::json pointsJson(const rope_estimator_cpp::PixelPoints& points) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index i = 0; i < points.rows(); ++i) out.push_back({points(i, 0), points(i, 1)});
  return out;
}

// "X,Y X,Y ..." -> the points; throws naming the malformed part.
rope_common::Polyline parseInitPoints(const std::string& text) {
  std::vector<std::pair<double, double>> points;
  std::istringstream words(text);
  std::string word;
  while (words >> word) {
    const auto comma = word.find(',');
    std::size_t used_x = 0, used_y = 0;
    double x = NAN, y = NAN;
    try {
      if (comma != std::string::npos) {
        x = std::stod(word.substr(0, comma), &used_x);
        y = std::stod(word.substr(comma + 1), &used_y);
      }
    } catch (const std::exception&) {
      used_x = 0;
    }
    if (comma == std::string::npos || used_x != comma || used_y != word.size() - comma - 1 ||
        !std::isfinite(x) || !std::isfinite(y))
      throw std::invalid_argument("--init-points: '" + word +
                                  "' is not X,Y (two finite numbers, pixels)");
    points.emplace_back(x, y);
  }
  if (points.size() < 2)
    throw std::invalid_argument("--init-points has " + std::to_string(points.size()) +
                                " point(s) in '" + text + "', expected at least 2");
  rope_common::Polyline out(static_cast<Eigen::Index>(points.size()), 2);
  for (std::size_t i = 0; i < points.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) << points[i].first, points[i].second;
  return out;
}

// The start refined from `init`: as given with --keep-points; fewer than 65 points with --scale
// auto as given too (ScaledRefiner joins them along the rope); else resampled to 65 at equal steps.
rope_common::Polyline startFrom(const rope_common::Polyline& init, bool keep_points,
                                bool scale_auto) {
  if (keep_points || (scale_auto && init.rows() < rope_common::kNumRopePoints)) return init;
  return rope_common::resamplePolyline(init, rope_common::kNumRopePoints);
}

// A start as given: a JSON file (path) or points from the command line (text).
struct InitSource {
  bool inline_points = false;
  std::string value;
};

}  // namespace

int main(int argc, char** argv) {
  std::string image_path, out_path, loss = "gmm";
  std::vector<InitSource> init_sources;
  int repeat = 1;
  bool keep_points = false, scale_auto = true;
  rope_estimator_cpp::RopeRefinerOptions options;
  rope_estimator_cpp::ScaleOptions scale;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
        return argv[++i];
      };
      if (arg == "--image")
        image_path = value();
      else if (arg == "--init")
        init_sources.push_back({false, value()});
      else if (arg == "--init-points")
        init_sources.push_back({true, value()});
      else if (arg == "--out")
        out_path = value();
      else if (arg == "--loss")
        loss = value();
      else if (arg == "--iterations")
        options.max_iterations = std::stoi(value());
      else if (arg == "--rigid-iterations")
        options.rigid_iterations = std::stoi(value());
      else if (arg == "--step")
        options.step_px = std::stod(value());
      else if (arg == "--rigid-sigma-scale")
        options.rigid_sigma_scale = std::stod(value());
      else if (arg == "--em-iterations")
        options.loss.em_iterations = std::stoi(value());
      else if (arg == "--bending-weight")
        options.regularizer.bending_weight = std::stod(value());
      else if (arg == "--max-bend")
        options.regularizer.max_bend_rad = std::stod(value());
      else if (arg == "--rope-length-px")
        options.regularizer.rope_length_px = std::stod(value());
      else if (arg == "--rope-length-weight")
        options.regularizer.rope_length_weight = std::stod(value());
      else if (arg == "--sigma")
        options.loss.sigma_px = std::stod(value());
      else if (arg == "--no-clip")
        options.loss.clip_occlusion = false;
      else if (arg == "--model-refresh")
        options.model_refresh = std::stoi(value());
      else if (arg == "--fit-radius-sigmas")
        options.fit_radius_sigmas = std::stod(value());
      else if (arg == "--repeat")
        repeat = std::stoi(value());
      else if (arg == "--keep-points")
        keep_points = true;
      else if (arg == "--slide")
        options.slide_px = std::stod(value());
      else if (arg == "--scale") {
        const std::string mode = value();
        if (mode != "auto" && mode != "off")
          throw std::invalid_argument("--scale is '" + mode + "', expected auto or off");
        scale_auto = mode == "auto";
      } else if (arg == "--width-px")
        scale.width_px = std::stod(value());
      else if (arg == "--straight-start")
        scale.follow_rope = false;
      else if (arg == "--level-width")
        scale.level_width_px = std::stod(value());
      else if (arg == "--smooth-weight")
        scale.smooth_weight = std::stod(value());
      else if (arg == "--wiggle-weight")
        scale.wiggle_weight = std::stod(value());
      else if (arg == "--finish-iterations")
        scale.finish_iterations = std::stoi(value());
      else if (arg == "--min-bend-radius")
        scale.min_bend_radius_widths = std::stod(value());
      else if (arg == "--fixed-iterations") {  // exactly --iterations, no early stop (timing)
        options.tolerance = -INFINITY;
        options.min_step_px = 0.0;
        options.step_decay = 1.0;
      } else
        throw std::invalid_argument("unknown argument " + arg);
    }
    if (image_path.empty() || init_sources.empty() || out_path.empty())
      throw std::invalid_argument("--image, --init (or --init-points) and --out are required");
    for (const InitSource& source : init_sources)
      if (source.inline_points) parseInitPoints(source.value);  // a usage error, exit 2
    if (loss != "gmm" && loss != "l2")
      throw std::invalid_argument("--loss is '" + loss + "', expected gmm or l2");
    if (options.max_iterations < 1) throw std::invalid_argument("--iterations must be at least 1");
    if (options.rigid_iterations < 0)
      throw std::invalid_argument("--rigid-iterations must be at least 0");
    if (!(options.step_px > 0)) throw std::invalid_argument("--step must be positive");
    if (options.loss.em_iterations < 0)
      throw std::invalid_argument("--em-iterations must be at least 0");
    if (!(options.loss.sigma_px > 0)) throw std::invalid_argument("--sigma must be positive");
    if (options.model_refresh < 1)
      throw std::invalid_argument("--model-refresh is " + std::to_string(options.model_refresh) +
                                  ", expected at least 1");
    if (!(options.fit_radius_sigmas > 0))
      throw std::invalid_argument("--fit-radius-sigmas must be positive");
    if (!(options.slide_px >= 0))
      throw std::invalid_argument("--slide is " + std::to_string(options.slide_px) +
                                  ", expected >= 0");
    if (!(options.regularizer.rope_length_px >= 0))
      throw std::invalid_argument("--rope-length-px is " +
                                  std::to_string(options.regularizer.rope_length_px) +
                                  ", expected >= 0 (0: unknown)");
    if (!(options.regularizer.rope_length_weight >= 0))
      throw std::invalid_argument("--rope-length-weight is " +
                                  std::to_string(options.regularizer.rope_length_weight) +
                                  ", expected >= 0");
    if (!(scale.width_px > 0.0) && scale.width_px != 0.0)
      throw std::invalid_argument("--width-px is " + std::to_string(scale.width_px) +
                                  ", expected > 0");
    if (scale.finish_iterations < 0)
      throw std::invalid_argument("--finish-iterations is " +
                                  std::to_string(scale.finish_iterations) + ", expected >= 0");
    if (!(scale.level_width_px >= 0.0))
      throw std::invalid_argument("--level-width is " + std::to_string(scale.level_width_px) +
                                  ", expected >= 0 (0: 4 px)");
    if (!(scale.wiggle_weight >= 0.0))
      throw std::invalid_argument("--wiggle-weight is " + std::to_string(scale.wiggle_weight) +
                                  ", expected >= 0");
    if (!(scale.smooth_weight >= 0.0))
      throw std::invalid_argument("--smooth-weight is " + std::to_string(scale.smooth_weight) +
                                  ", expected >= 0");
    if (!(scale.min_bend_radius_widths >= 0.0))
      throw std::invalid_argument("--min-bend-radius is " +
                                  std::to_string(scale.min_bend_radius_widths) +
                                  ", expected >= 0 (0: --max-bend alone)");
    if (repeat < 1)
      throw std::invalid_argument("--repeat is " + std::to_string(repeat) +
                                  ", expected at least 1");
  } catch (const std::exception& error) {
    return fail(std::string(error.what()) +
                    "\nusage: refine_image --image IMG (--init INIT.json | --init-points \"X,Y X,Y "
                    "...\")... "
                    "--out OUT.json [--loss gmm|l2] "
                    "[--iterations N] [--rigid-iterations N] [--rigid-sigma-scale S] [--step PX] "
                    "[--em-iterations N] [--bending-weight W] [--max-bend RAD] [--sigma PX] "
                    "[--model-refresh N] [--fit-radius-sigmas S] [--no-clip] [--fixed-iterations] "
                    "[--repeat N] "
                    "[--keep-points] [--slide PX] [--rope-length-px PX [--rope-length-weight W]] "
                    "[--scale auto|off] [--width-px PX] [--level-width PX] "
                    "[--finish-iterations N] [--min-bend-radius WIDTHS] [--smooth-weight W] "
                    "[--straight-start]",
                2);
  }
  options.loss.kind =
      loss == "gmm" ? rope_estimator_cpp::LossKind::kGmm : rope_estimator_cpp::LossKind::kL2;

  const cv::Mat bgr = cv::imread(image_path, cv::IMREAD_COLOR);
  if (bgr.empty()) return fail("cannot read the image " + image_path);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  std::vector<rope_estimator_cpp::PixelPoints> starts;
  for (const InitSource& source : init_sources) {
    const std::string& init_path = source.value;
    rope_common::Polyline init;
    if (source.inline_points) {
      init = parseInitPoints(source.value);
      if (keep_points && init.rows() != rope_common::kNumRopePoints)
        return fail("--init-points has " + std::to_string(init.rows()) +
                    " points; --keep-points "
                    "needs " +
                    std::to_string(rope_common::kNumRopePoints));
      starts.push_back(startFrom(init, keep_points, scale_auto));
      continue;
    }
    try {
      std::ifstream in(init_path);
      if (!in) return fail("cannot read " + init_path);
      nlohmann::json j;
      in >> j;
      if (!j.contains("points_px") || !j["points_px"].is_array())
        return fail(init_path + ": points_px is missing or not a list");
      const auto& points = j["points_px"];
      if (points.size() < 2)
        return fail(init_path + ": points_px has " + std::to_string(points.size()) +
                    " points, expected at least 2");
      init.resize(static_cast<Eigen::Index>(points.size()), 2);
      for (std::size_t i = 0; i < points.size(); ++i) {
        if (!points[i].is_array() || points[i].size() != 2 || !points[i][0].is_number() ||
            !points[i][1].is_number())
          return fail(init_path + ": points_px[" + std::to_string(i) +
                      "] is not an [x, y] pair of numbers");
        init(static_cast<Eigen::Index>(i), 0) = points[i][0].get<double>();
        init(static_cast<Eigen::Index>(i), 1) = points[i][1].get<double>();
      }
      if (!init.allFinite()) return fail(init_path + ": points_px has a non-finite value");
      if (keep_points && init.rows() != rope_common::kNumRopePoints)
        return fail(init_path + ": points_px has " + std::to_string(init.rows()) +
                    " points; --keep-points needs " + std::to_string(rope_common::kNumRopePoints));
      starts.push_back(startFrom(init, keep_points, scale_auto));
    } catch (const nlohmann::json::exception& error) {
      return fail(init_path + ": " + error.what());
    } catch (const std::exception& error) {
      return fail(init_path + ": " + error.what());
    }
  }
  try {
    // --scale off: the values as the image's pixels (a given width of tuned_width_px is scale 1).
    if (!scale_auto) scale.width_px = scale.tuned_width_px;
    const rope_estimator_cpp::ScaledRefiner refiner(options, scale);
    rope_estimator_cpp::CandidateRefinement choice;
    rope_estimator_cpp::ScaledRefinerResult first;
    std::vector<double> times;
    for (int run = 0; run < repeat; ++run) {
      const auto t0 = std::chrono::steady_clock::now();
      choice.results.clear();
      for (std::size_t k = 0; k < starts.size(); ++k) {
        const rope_estimator_cpp::ScaledRefinerResult scaled = refiner.refine(rgb, starts[k]);
        if (k == 0) first = scaled;
        choice.results.push_back(scaled.refined);
      }
      choice.score = {0.0};
      choice.best = 0;
      if (starts.size() > 1) {
        std::vector<rope_estimator_cpp::PixelPoints> refined;
        for (const auto& r : choice.results) refined.push_back(r.points);
        const rope_estimator_cpp::RopeRefiner judge(
            rope_estimator_cpp::scaledOptions(options, first.scale));
        choice.score = judge.crossScore(rgb, refined);
        choice.best = static_cast<int>(std::min_element(choice.score.begin(), choice.score.end()) -
                                       choice.score.begin());
      }
      times.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    const rope_estimator_cpp::RopeRefinerResult& result = choice.results[choice.best];
    const double wall_ms_first = times.front();
    std::sort(times.begin(), times.end());
    const double wall_ms = times.size() % 2
                               ? times[times.size() / 2]
                               : 0.5 * (times[times.size() / 2 - 1] + times[times.size() / 2]);
    nlohmann::json out;
    out["points_px"] = pointsJson(result.points);
    out["loss"] = result.loss;
    out["final_loss"] = result.loss.empty() ? NAN : result.loss.back();
    out["image_loss"] = result.image_loss;
    out["iterations"] = result.iterations;
    out["rigid_iterations"] = result.rigid_iterations;
    out["slide_px"] = result.slide_px;
    out["wall_ms"] = wall_ms;
    out["wall_ms_first"] = wall_ms_first;
    out["repeat"] = repeat;
    out["confidence"] = std::vector<double>(result.confidence.data(),
                                            result.confidence.data() + result.confidence.size());
    out["image_size"] = {rgb.cols, rgb.rows};
    out["width_px"] = scale_auto && first.width_px > 0.0 ? nlohmann::json(first.width_px)
                                                         : nlohmann::json(nullptr);
    out["width_measured"] = scale_auto && first.width_measured;
    out["scale"] = first.scale;
    out["pyramid_level"] = first.level;
    out["max_bend_rad"] = first.max_bend_rad;
    out["stage_ms"] = {{"width", first.width_ms},
                       {"start", first.start_ms},
                       {"level", first.level_ms},
                       {"finish", first.finish_ms}};
    out["level_iterations"] = first.level_iterations;
    out["finish_iterations"] = first.finish_iterations;
    if (starts.size() > 1) {
      out["best"] = choice.best;
      out["score"] = choice.score;
      out["candidates"] = nlohmann::json::array();
      for (const auto& candidate : choice.results) {
        nlohmann::json c;
        c["points_px"] = pointsJson(candidate.points);
        c["loss"] = candidate.loss;
        c["iterations"] = candidate.iterations;
        out["candidates"].push_back(c);
      }
    }
    std::ofstream(out_path) << out.dump(1);
    if (starts.size() > 1)
      std::cout << "start " << choice.best << " of " << starts.size()
                << " explains the image best; ";
    std::cout << "refined " << result.iterations << " iterations in " << wall_ms << " ms, loss "
              << result.loss.front() << " -> "
              << *std::min_element(result.loss.begin(), result.loss.end()) << "; wrote " << out_path
              << "\n";
  } catch (const std::exception& error) {
    return fail(error.what());
  }
  return 0;
}
