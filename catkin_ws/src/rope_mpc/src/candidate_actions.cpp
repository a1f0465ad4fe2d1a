#include "rope_mpc/candidate_actions.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace rope_mpc {
namespace {

void require(bool ok, const std::string& field, double value, const std::string& rule) {
  if (!ok) {
    throw std::invalid_argument(field + " is " + std::to_string(value) + ", expected " + rule);
  }
}

}  // namespace

void CandidateParams::validate() const {
  require(horizon >= 1, "horizon", horizon, ">= 1");
  require(std::isfinite(max_action_m) && max_action_m > 0.0, "max_action_m", max_action_m,
          "a positive length");
  require(initial_fraction > 0.0 && initial_fraction <= 1.0, "initial_fraction", initial_fraction,
          "in (0, 1]");
  require(sigma_end_fraction >= 0.0, "sigma_end_fraction", sigma_end_fraction, ">= 0");
  require(sigma_curve_fraction >= 0.0, "sigma_curve_fraction", sigma_curve_fraction, ">= 0");
}

Eigen::Vector2d goalDirection(const Eigen::Vector2d& from_m, const Eigen::Vector2d& to_m) {
  const Eigen::Vector2d along = to_m - from_m;
  const double length = along.norm();
  return length > 1e-12 ? Eigen::Vector2d(along / length) : Eigen::Vector2d::UnitX();
}

Displacements initialSequence(const Eigen::Vector2d& from_m, const Eigen::Vector2d& to_m,
                              const CandidateParams& params) {
  const Eigen::Vector2d e1 = goalDirection(from_m, to_m);
  const double step = params.initial_fraction * params.max_action_m;
  double remaining = (to_m - from_m).norm();
  Displacements actions = Displacements::Zero(params.horizon, 2);
  for (int t = 0; t < params.horizon; ++t) {
    const double length = std::min(step, remaining);
    actions.row(t) = (length * e1).transpose();
    remaining -= length;
  }
  return actions;
}

Displacements perturbSequence(const Displacements& initial, const Eigen::Vector2d& e1,
                              const SequenceNoise& noise, const CandidateParams& params) {
  const int horizon = static_cast<int>(initial.rows());
  const Eigen::Vector2d e2(-e1.y(), e1.x());
  Displacements actions = initial;
  for (int t = 1; t <= horizon; ++t) {
    const double curve = noise.delta_c_m * std::cos((t - 0.5) * M_PI / horizon);
    Eigen::Vector2d a = initial.row(t - 1).transpose() +
                        Eigen::Vector2d(noise.delta_x_m, noise.delta_y_m) + curve * e2;
    const double length = a.norm();
    if (length > params.max_action_m) a *= params.max_action_m / length;
    actions.row(t - 1) = a.transpose();
  }
  return actions;
}

std::vector<Displacements> candidateSequences(const Eigen::Vector2d& from_m,
                                              const Eigen::Vector2d& to_m, int count,
                                              const CandidateParams& params, std::mt19937& rng) {
  params.validate();
  if (count < 1)
    throw std::invalid_argument("count is " + std::to_string(count) + ", expected >= 1");
  const Eigen::Vector2d e1 = goalDirection(from_m, to_m);
  const Displacements initial = initialSequence(from_m, to_m, params);
  std::normal_distribution<double> end(0.0, params.sigma_end_fraction * params.max_action_m);
  std::normal_distribution<double> curve(0.0, params.sigma_curve_fraction * params.max_action_m);
  std::vector<Displacements> sequences;
  sequences.reserve(count);
  sequences.push_back(perturbSequence(initial, e1, SequenceNoise{}, params));
  for (int k = 1; k < count; ++k) {
    SequenceNoise noise;
    noise.delta_x_m = end(rng);
    noise.delta_y_m = end(rng);
    noise.delta_c_m = curve(rng);
    sequences.push_back(perturbSequence(initial, e1, noise, params));
  }
  return sequences;
}

}  // namespace rope_mpc
