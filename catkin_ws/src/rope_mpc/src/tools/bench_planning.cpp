// bench_planning: the time of one planning step through a running dynamics server, for MPPI and
// the baselines side by side in one run, on the same random start/goal pairs.
//
//   rosrun rope_mpc bench_planning [--steps N] [--seed S] [--budget-s B] [--json]
//
// Needs a master and dynamics_server (scripts/bench_planning starts both). Per policy: the median
// and the maximum wall time of a step (MPPI: 33 candidates x 30 samples of 10 actions, then the
// averaged sequences; random shooting: the same 990 samples; greedy: no model), the rollouts per
// step, and MPPI's median as a fraction of the budget (default 1.5 s).
#include <algorithm>
#include <chrono>
#include <iomanip>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <ros/ros.h>

#include "rope_common/rope_geometry.h"
#include "rope_mpc/baseline_policies.h"
#include "rope_mpc/service_rollout_model.h"

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "bench_planning", ros::init_options::AnonymousName);
  int steps = 10;
  unsigned seed = 1;
  double budget_s = 1.5;
  bool json = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--steps" && i + 1 < argc)
      steps = std::stoi(argv[++i]);
    else if (arg == "--seed" && i + 1 < argc)
      seed = static_cast<unsigned>(std::stoul(argv[++i]));
    else if (arg == "--budget-s" && i + 1 < argc)
      budget_s = std::stod(argv[++i]);
    else if (arg == "--json")
      json = true;
    else {
      std::cerr << "usage: bench_planning [--steps N] [--seed S] [--budget-s B] [--json]\n"
                << "unknown argument '" << arg << "'\n";
      return 2;
    }
  }
  if (steps < 1) {
    std::cerr << "bench_planning: --steps is " << steps << ", expected >= 1\n";
    return 2;
  }
  ros::NodeHandle nh;
  if (!ros::service::waitForService("dynamics/rollout", ros::Duration(60.0))) {
    std::cerr << "bench_planning: no /dynamics/rollout service (start dynamics_server)\n";
    return 1;
  }
  rope_mpc::ServiceRolloutModel model(nh, "dynamics/rollout");
  rope_mpc::MppiParams params;
  params.seed = seed;
  rope_mpc::MppiPlanner mppi(params);
  rope_mpc::RandomShootingPlanner shooting(33 * params.samples_per_node, params.candidates, seed);
  std::mt19937_64 rng(seed);
  rope_common::RandomRopeParams rope;
  std::vector<double> t_mppi, t_shooting, t_greedy;
  int rollouts_mppi = 0, rollouts_shooting = 0;
  const auto time_of = [](auto&& f) {
    const auto start = std::chrono::steady_clock::now();
    f();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  try {
    model.costs(
        rope_common::resampleToState(rope_common::randomBSplineRope(rng, rope)), {0},
        {rope_mpc::Displacements::Zero(10, 2)},
        rope_common::resampleToState(rope_common::randomBSplineRope(rng, rope)));  // warm-up
    for (int s = 0; s < steps; ++s) {
      const auto start = rope_common::resampleToState(rope_common::randomBSplineRope(rng, rope));
      const auto goal = rope_common::resampleToState(rope_common::randomBSplineRope(rng, rope));
      t_mppi.push_back(time_of([&] { rollouts_mppi = mppi.plan(start, goal, model).rollouts; }));
      t_shooting.push_back(
          time_of([&] { rollouts_shooting = shooting.plan(start, goal, model).rollouts; }));
      t_greedy.push_back(
          time_of([&] { rope_mpc::greedyPlan(start, goal, params.candidates.max_action_m); }));
      std::cerr << "bench_planning: step " << s + 1 << "/" << steps << ": MPPI " << std::fixed
                << std::setprecision(3) << t_mppi.back() << " s, random shooting "
                << t_shooting.back() << " s\n";
    }
  } catch (const std::exception& error) {
    std::cerr << "bench_planning: " << error.what() << "\n";
    return 1;
  }
  const double m = median(t_mppi);
  std::ostringstream out;
  out << std::setprecision(4);
  if (json) {
    out << "{\"steps\": " << steps << ", \"mppi_median_s\": " << m
        << ", \"mppi_max_s\": " << *std::max_element(t_mppi.begin(), t_mppi.end())
        << ", \"mppi_rollouts\": " << rollouts_mppi
        << ", \"random_shooting_median_s\": " << median(t_shooting)
        << ", \"random_shooting_rollouts\": " << rollouts_shooting
        << ", \"greedy_median_s\": " << median(t_greedy) << ", \"budget_s\": " << budget_s
        << ", \"mppi_fraction_of_budget\": " << m / budget_s << "}\n";
  } else {
    out << "policy            median [s]   max [s]   rollouts per step\n"
        << "MPPI              " << m << "   " << *std::max_element(t_mppi.begin(), t_mppi.end())
        << "   " << rollouts_mppi << "\n"
        << "random shooting   " << median(t_shooting) << "   "
        << *std::max_element(t_shooting.begin(), t_shooting.end()) << "   " << rollouts_shooting
        << "\n"
        << "greedy            " << median(t_greedy) << "   "
        << *std::max_element(t_greedy.begin(), t_greedy.end()) << "   0\n"
        << "MPPI median / budget " << budget_s << " s: " << m / budget_s << "\n";
  }
  std::cout << out.str();
  return 0;
}
