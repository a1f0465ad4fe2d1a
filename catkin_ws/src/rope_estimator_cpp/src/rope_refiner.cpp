#include "rope_estimator_cpp/rope_refiner.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace rope_estimator_cpp {

namespace {

const RopeRefinerOptions& checked(const RopeRefinerOptions& options) {
  if (options.model_refresh < 1)
    throw std::invalid_argument("model_refresh is " + std::to_string(options.model_refresh) +
                                ", expected at least 1");
  if (!(options.slide_px >= 0.0) || !(options.slide_step_px > 0.0))
    throw std::invalid_argument("slide_px is " + std::to_string(options.slide_px) +
                                " and slide_step_px " + std::to_string(options.slide_step_px) +
                                ", expected >= 0 and > 0");
  return options;
}

ImageLossOptions fitting(ImageLossOptions options, double radius_sigmas) {
  options.radius_sigmas = radius_sigmas;
  return options;
}

/// Every point of the chain moved `shift` pixels of arc length along the chain's own polyline
/// (past an end, on along the end segment's direction).
PixelPoints slidAlong(const PixelPoints& x, double shift) {
  const Eigen::Index n = x.rows();
  std::vector<double> arc(static_cast<std::size_t>(n), 0.0);
  for (Eigen::Index i = 1; i < n; ++i) arc[i] = arc[i - 1] + (x.row(i) - x.row(i - 1)).norm();
  PixelPoints out(n, 2);
  Eigen::Index j = 0;  // segment j runs from point j to j + 1
  for (Eigen::Index i = 0; i < n; ++i) {
    const double target = arc[i] + shift;
    while (j < n - 2 && arc[j + 1] < target) ++j;
    while (j > 0 && arc[j] > target) --j;
    const double length = arc[j + 1] - arc[j];
    const double t = length > 0.0 ? (target - arc[j]) / length : 0.0;  // < 0 or > 1 past the ends
    out.row(i) = x.row(j) + t * (x.row(j + 1) - x.row(j));
  }
  return out;
}

ImageLossOptions widened(ImageLossOptions options, double scale) {
  if (!(scale > 0.0))
    throw std::invalid_argument("rigid_sigma_scale is " + std::to_string(scale) + ", expected > 0");
  options.sigma_px *= scale;
  return options;
}

// A stage's colour model: fitted to the state every `refresh` evaluations, held in between.
struct HeldModel {
  explicit HeldModel(TargetCache* cache) : cache(*cache) {}
  TwoClusterColorModel model;
  TargetCache& cache;  // shared by the stages of one refinement (reset at every fit)
  int age = -1;        // evaluations since the fit; -1: none yet

  bool due(int refresh) const { return age < 0 || age >= refresh; }
  void fit(const ImageLoss& loss, const cv::Mat& rgb32, const PixelPoints& x) {
    model = loss.fitModel(rgb32, x);
    cache.reset(rgb32.cols, rgb32.rows);
    age = 0;
  }
  ImageLossResult evaluate(const ImageLoss& loss, const cv::Mat& rgb32, const PixelPoints& x) {
    ++age;
    return loss.evaluateWithModel(rgb32, x, model, &cache);
  }
};

}  // namespace

RopeRefiner::RopeRefiner(const RopeRefinerOptions& options)
    : options_(checked(options)),
      loss_(options.loss),
      rigid_loss_(widened(options.loss, options.rigid_sigma_scale)),
      fit_loss_(fitting(options.loss, options.fit_radius_sigmas)),
      rigid_fit_loss_(
          widened(fitting(options.loss, options.fit_radius_sigmas), options.rigid_sigma_scale)) {}

PixelPoints RopeRefiner::rigidAlign(const cv::Mat& rgb32, const PixelPoints& initial,
                                    const ChainRegularizer& regularizer, TargetCache* cache,
                                    RopeRefinerResult* result) const {
  // x = R(theta) (initial - c) + c + t, parameters q = (t_x, t_y, a = theta r_g), pixels.
  const Eigen::RowVector2d c = initial.colwise().mean();
  const PixelPoints centred = initial.rowwise() - c;
  const double r_g = std::max(1.0, std::sqrt(centred.rowwise().squaredNorm().mean()));
  PixelPoints unused = PixelPoints::Zero(initial.rows(), 2);
  const double fixed = regularizer.evaluate(initial, &unused);  // a rigid motion keeps it
  auto place = [&](const Eigen::Vector3d& q, PixelPoints* turned) {
    const double theta = q[2] / r_g, ct = std::cos(theta), st = std::sin(theta);
    turned->resize(initial.rows(), 2);
    turned->col(0) = ct * centred.col(0) - st * centred.col(1);
    turned->col(1) = st * centred.col(0) + ct * centred.col(1);
    return PixelPoints((turned->rowwise() + c).rowwise() + Eigen::RowVector2d(q[0], q[1]));
  };
  Eigen::Vector3d q = Eigen::Vector3d::Zero(), best_q = q, best_grad = q;
  double step = options_.rigid_step_px, best_loss = INFINITY;
  PixelPoints turned;
  HeldModel held(cache);
  for (int it = 0; it < options_.rigid_iterations; ++it) {
    const PixelPoints x = place(q, &turned);
    if (held.due(options_.model_refresh)) {
      held.fit(rigid_fit_loss_, rgb32, place(best_q, &turned));
      if (it > 0) {  // the best so far scored again under the new model
        const ImageLossResult again = held.evaluate(rigid_loss_, rgb32, place(best_q, &turned));
        const PixelPoints& g = again.gradient;
        best_grad << g.col(0).sum(), g.col(1).sum(),
            (turned.col(0).cwiseProduct(g.col(1)) - turned.col(1).cwiseProduct(g.col(0))).sum() /
                r_g;
        best_loss = again.loss;
      }
      place(q, &turned);
    }
    const ImageLossResult image = held.evaluate(rigid_loss_, rgb32, x);
    result->loss.push_back(image.loss + fixed);
    result->image_loss.push_back(image.loss);
    ++result->rigid_iterations;
    if (image.loss < best_loss) {
      // dL/dt = sum of the point gradients; dL/dtheta = sum of turned_i x g_i; dL/da = / r_g.
      const PixelPoints& g = image.gradient;
      best_grad << g.col(0).sum(), g.col(1).sum(),
          (turned.col(0).cwiseProduct(g.col(1)) - turned.col(1).cwiseProduct(g.col(0))).sum() / r_g;
      best_loss = image.loss;
      best_q = q;
      if (it > 0) step *= options_.rigid_step_growth;
    } else {
      step *= options_.step_decay;  // back to the best and a shorter step along its gradient
    }
    const double norm = best_grad.norm();
    if (!(norm > 0.0) || step < options_.min_step_px) break;
    q = best_q - step * best_grad / norm;
  }
  return place(best_q, &turned);
}

PixelPoints RopeRefiner::slideAlong(const cv::Mat& rgb32, const PixelPoints& x, TargetCache* cache,
                                    RopeRefinerResult* result) const {
  HeldModel held(cache);
  held.fit(fit_loss_, rgb32, x);
  const int steps = static_cast<int>(std::floor(options_.slide_px / options_.slide_step_px + 1e-9));
  double best_loss = held.evaluate(loss_, rgb32, x).loss, best_shift = 0.0;
  for (int k = 1; k <= steps; ++k) {
    for (const double shift : {k * options_.slide_step_px, -k * options_.slide_step_px}) {
      const double loss = held.evaluate(loss_, rgb32, slidAlong(x, shift)).loss;
      if (loss < best_loss) {
        best_loss = loss;
        best_shift = shift;
      }
    }
  }
  result->slide_px = best_shift;
  return best_shift == 0.0 ? x : slidAlong(x, best_shift);
}

RopeRefinerResult RopeRefiner::refine(const cv::Mat& rgb, const PixelPoints& initial) const {
  if (initial.rows() < 2 || !initial.allFinite())
    throw std::invalid_argument("initial rope needs at least 2 finite points");
  const cv::Mat rgb32 = toFloatRgb(rgb);
  const ChainRegularizer regularizer(options_.regularizer);
  RopeRefinerResult result;
  constexpr double kBeta1 = 0.9, kBeta2 = 0.999, kEpsilon = 1e-8;
  TargetCache cache;
  PixelPoints x = options_.rigid_iterations > 0
                      ? rigidAlign(rgb32, initial, regularizer, &cache, &result)
                      : initial;
  if (options_.slide_px > 0.0) x = slideAlong(rgb32, x, &cache, &result);
  PixelPoints m = PixelPoints::Zero(x.rows(), 2), v = PixelPoints::Zero(x.rows(), 2);
  double step = options_.step_px;
  PixelPoints best = x;
  double best_loss = INFINITY;
  const int offset = static_cast<int>(result.loss.size());
  HeldModel held(&cache);
  for (int it = 0; it < options_.max_iterations; ++it) {
    if (held.due(options_.model_refresh)) {
      held.fit(fit_loss_, rgb32, best_loss < INFINITY ? best : x);
      if (best_loss < INFINITY) {  // the best so far scored again under the new model
        PixelPoints unused = PixelPoints::Zero(x.rows(), 2);
        best_loss = held.evaluate(loss_, rgb32, best).loss + regularizer.evaluate(best, &unused);
      }
    }
    ImageLossResult image = held.evaluate(loss_, rgb32, x);
    PixelPoints gradient = image.gradient;
    const double total = image.loss + regularizer.evaluate(x, &gradient);
    result.loss.push_back(total);
    result.image_loss.push_back(image.loss);
    if (total < best_loss) {
      best_loss = total;
      best = x;
    } else {
      step *= options_.step_decay;
    }
    const int n = static_cast<int>(result.loss.size()) - offset;
    if (step < options_.min_step_px) break;
    if (n > std::max(options_.min_iterations, options_.patience)) {
      const double before = result.loss[offset + n - 1 - options_.patience];
      if (before - best_loss < options_.tolerance * std::max(1.0, std::abs(before))) break;
    }
    m = kBeta1 * m + (1.0 - kBeta1) * gradient;
    v = kBeta2 * v + (1.0 - kBeta2) * gradient.cwiseProduct(gradient);
    const double c1 = 1.0 - std::pow(kBeta1, it + 1), c2 = 1.0 - std::pow(kBeta2, it + 1);
    x.array() -= step * (m.array() / c1) / ((v.array() / c2).sqrt() + kEpsilon);
    ++result.iterations;
  }
  x = best;  // the lowest loss seen
  result.points = x;
  // Confidence: how rope-coloured the pixels under each point's segments are.
  const RopeRenderer renderer(options_.loss.sigma_px, 1.0);
  const RopeRender core = renderer.render(x, rgb32.cols, rgb32.rows);
  // The point stage's colour model (fitted at most model_refresh evaluations ago).
  const TwoClusterColorModel last_model = held.age >= 0 ? held.model : fit_loss_.fitModel(rgb32, x);
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(x.rows()), count = Eigen::VectorXd::Zero(x.rows());
  for (std::size_t k = 0; k < core.pixel.size(); ++k) {
    const cv::Vec3f c = rgb32.at<cv::Vec3f>(core.pixel[k] / rgb32.cols, core.pixel[k] % rgb32.cols);
    const double p_new = last_model.ropeResponsibility(Eigen::Vector3d(c[0], c[1], c[2]));
    for (const int point : {core.segment[k], core.segment[k] + 1}) {
      sum[point] += p_new;
      count[point] += 1.0;
    }
  }
  result.confidence = (count.array() > 0).select(sum.array() / count.array().max(1.0), 0.0);
  return result;
}

std::vector<double> RopeRefiner::crossScore(const cv::Mat& rgb,
                                            const std::vector<PixelPoints>& states) const {
  const cv::Mat rgb32 = toFloatRgb(rgb);
  const ChainRegularizer regularizer(options_.regularizer);
  std::vector<TwoClusterColorModel> models;
  for (const PixelPoints& state : states) {
    if (state.rows() < 2 || !state.allFinite())
      throw std::invalid_argument("a rope state to score needs at least 2 finite points");
    models.push_back(fit_loss_.fitModel(rgb32, state));
  }
  std::vector<double> score;
  for (const PixelPoints& state : states) {
    PixelPoints unused = PixelPoints::Zero(state.rows(), 2);
    double sum = 0.0;
    for (const TwoClusterColorModel& model : models)
      sum += loss_.evaluateWithModel(rgb32, state, model).loss;
    score.push_back(sum / static_cast<double>(models.size()) +
                    regularizer.evaluate(state, &unused));
  }
  return score;
}

CandidateRefinement RopeRefiner::refineCandidates(const cv::Mat& rgb,
                                                  const std::vector<PixelPoints>& initials) const {
  if (initials.empty()) throw std::invalid_argument("refineCandidates needs at least one start");
  CandidateRefinement out;
  std::vector<PixelPoints> refined;
  for (const PixelPoints& initial : initials) {
    out.results.push_back(refine(rgb, initial));
    refined.push_back(out.results.back().points);
  }
  out.score = refined.size() > 1 ? crossScore(rgb, refined) : std::vector<double>{0.0};
  out.best =
      static_cast<int>(std::min_element(out.score.begin(), out.score.end()) - out.score.begin());
  return out;
}

}  // namespace rope_estimator_cpp
