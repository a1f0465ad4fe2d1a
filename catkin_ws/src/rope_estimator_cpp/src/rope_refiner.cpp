#include "rope_estimator_cpp/rope_refiner.h"

#include <cmath>
#include <stdexcept>

namespace rope_estimator_cpp {

RopeRefiner::RopeRefiner(const RopeRefinerOptions& options)
    : options_(options), loss_(options.loss) {}

RopeRefinerResult RopeRefiner::refine(const cv::Mat& rgb, const PixelPoints& initial) const {
  if (initial.rows() < 2 || !initial.allFinite())
    throw std::invalid_argument("initial rope needs at least 2 finite points");
  const cv::Mat rgb32 = toFloatRgb(rgb);
  const ChainRegularizer regularizer(options_.regularizer);
  RopeRefinerResult result;
  PixelPoints x = initial;
  PixelPoints m = PixelPoints::Zero(x.rows(), 2), v = PixelPoints::Zero(x.rows(), 2);
  constexpr double kBeta1 = 0.9, kBeta2 = 0.999, kEpsilon = 1e-8;
  double step = options_.step_px;
  PixelPoints best = x;
  double best_loss = INFINITY;
  for (int it = 0; it < options_.max_iterations; ++it) {
    ImageLossResult image = loss_.evaluate(rgb32, x);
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
    const int n = static_cast<int>(result.loss.size());
    if (step < options_.min_step_px) break;
    if (n > std::max(options_.min_iterations, options_.patience)) {
      const double before = result.loss[n - 1 - options_.patience];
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
  const ImageLossResult last = loss_.evaluate(rgb32, x);
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(x.rows()), count = Eigen::VectorXd::Zero(x.rows());
  for (std::size_t k = 0; k < core.pixel.size(); ++k) {
    const cv::Vec3f c = rgb32.at<cv::Vec3f>(core.pixel[k] / rgb32.cols, core.pixel[k] % rgb32.cols);
    const double p_new = last.model.ropeResponsibility(Eigen::Vector3d(c[0], c[1], c[2]));
    for (const int point : {core.segment[k], core.segment[k] + 1}) {
      sum[point] += p_new;
      count[point] += 1.0;
    }
  }
  result.confidence = (count.array() > 0).select(sum.array() / count.array().max(1.0), 0.0);
  return result;
}

}  // namespace rope_estimator_cpp
