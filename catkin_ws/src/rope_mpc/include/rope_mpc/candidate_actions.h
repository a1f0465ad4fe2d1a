// Heuristic action sequences with exploration noise for one grasp node (paper Appendix IV).
#pragma once

#include <random>
#include <vector>

#include <Eigen/Core>

namespace rope_mpc {

/// Planar displacements of one sequence: row t is action t (metres, frame `table`).
using Displacements = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

/// The exploration noise of one sequence (metres): (delta_x, delta_y) is added to every action and
/// moves the end point by horizon * (delta_x, delta_y); delta_c bends the path without moving its
/// end point.
struct SequenceNoise {
  double delta_x_m = 0.0;
  double delta_y_m = 0.0;
  double delta_c_m = 0.0;
};

/// How sequences are made and perturbed.
struct CandidateParams {
  int horizon = 10;                   ///< actions per sequence
  double max_action_m = 0.03;         ///< a_max: the largest displacement of one action, metres
  double initial_fraction = 0.8;      ///< the heuristic's step: initial_fraction * a_max along e1
  double sigma_end_fraction = 0.15;   ///< delta_x, delta_y ~ N(0, (sigma_end_fraction a_max)^2)
  double sigma_curve_fraction = 0.5;  ///< delta_c ~ N(0, (sigma_curve_fraction a_max)^2)

  /// Throws std::invalid_argument naming the field for a value out of range.
  void validate() const;
};

/// The heuristic sequence for a node at `from_m` whose goal position is `to_m`: every action
/// initial_fraction * a_max along e1 (the unit vector from `from_m` to `to_m`), the last ones
/// clipped so that the node lands on `to_m` when the goal is closer than the sequence reaches
/// (then the remaining actions are zero). A node already on its goal gets zero actions.
Displacements initialSequence(const Eigen::Vector2d& from_m, const Eigen::Vector2d& to_m,
                              const CandidateParams& params);

/// a_t = a_init_t + (delta_x, delta_y) + delta_c cos((t - 1/2) pi / H) e2 for t = 1..H, with e2
/// the unit vector perpendicular (counter-clockwise) to e1. The phase t - 1/2 makes the curve
/// terms sum to exactly zero (the paper's cos(t pi / H) sums to -1 over t = 1..H and would move
/// the end point by -delta_c e2). Each action is then scaled down to a_max if longer.
Displacements perturbSequence(const Displacements& initial, const Eigen::Vector2d& e1,
                              const SequenceNoise& noise, const CandidateParams& params);

/// `count` sequences for one node: the first is the heuristic itself, the others perturbed with
/// noise drawn from `rng`.
std::vector<Displacements> candidateSequences(const Eigen::Vector2d& from_m,
                                              const Eigen::Vector2d& to_m, int count,
                                              const CandidateParams& params, std::mt19937& rng);

/// The unit vector from `from_m` to `to_m` (+x when they coincide).
Eigen::Vector2d goalDirection(const Eigen::Vector2d& from_m, const Eigen::Vector2d& to_m);

}  // namespace rope_mpc
