// bench_sim: simulated actions per second on one core, and wall milliseconds per action.
//   rosrun panda_bullet_sim bench_sim [--actions N] [--seed S] [--params FILE] [--set k=v]... [--json]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "panda_bullet_sim/rope_world.h"

namespace {

int usage(const char* error) {
  std::cerr << "bench_sim: " << error << "\n"
            << "usage: bench_sim [--actions N] [--seed S] [--params FILE] [--set key=value]... "
               "[--json]\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  int actions = 200;
  unsigned long seed = 0;
  bool json = false;
  std::string params_file;
  std::vector<std::string> overrides;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
    if (arg == "--actions") actions = std::atoi(value().c_str());
    else if (arg == "--seed") seed = std::stoul(value());
    else if (arg == "--params") params_file = value();
    else if (arg == "--set") overrides.push_back(value());
    else if (arg == "--json") json = true;
    else return usage(("unknown argument " + arg).c_str());
  }
  if (actions < 1) return usage("--actions must be at least 1");
  try {
    const auto params = panda_bullet_sim::loadRopeParams(params_file, overrides);
    std::mt19937_64 rng(seed);
    panda_bullet_sim::RopeWorld world(params);
    world.resetRandom(rng);
    std::uniform_int_distribution<int> node(0, 64);
    std::uniform_real_distribution<double> length(0.01, 0.03), angle(-M_PI, M_PI);
    double sim_s = 0.0;
    int steps = 0, settled = 0, rejected = 0;
    const auto start = std::chrono::steady_clock::now();
    for (int a = 0; a < actions; ++a) {
      const double l = length(rng), t = angle(rng);
      try {
        const auto report = world.applyAction(node(rng), {l * std::cos(t), l * std::sin(t)});
        sim_s += report.simulated_s;
        steps += report.steps;
        settled += report.settled;
      } catch (const std::invalid_argument&) {
        ++rejected;  // would leave the workspace: drawn again below
        --a;
      }
    }
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double per_s = actions / wall_s;
    if (json) {
      std::printf(
          "{\"actions\": %d, \"wall_s\": %.4f, \"actions_per_s\": %.2f, \"ms_per_action\": %.3f, "
          "\"sim_s_per_action\": %.4f, \"steps_per_action\": %.1f, \"settled_fraction\": %.3f, "
          "\"us_per_step\": %.2f, \"num_nodes\": %d}\n",
          actions, wall_s, per_s, 1000.0 * wall_s / actions, sim_s / actions,
          static_cast<double>(steps) / actions, static_cast<double>(settled) / actions,
          1e6 * wall_s / steps, params.num_nodes);
    } else {
      std::printf("%d actions in %.2f s: %.1f actions/s, %.2f ms per action\n", actions, wall_s,
                  per_s, 1000.0 * wall_s / actions);
      std::printf("%.3f simulated s and %.0f steps per action (%.1f us per step), %.0f %% settled\n",
                  sim_s / actions, static_cast<double>(steps) / actions, 1e6 * wall_s / steps,
                  100.0 * settled / actions);
    }
  } catch (const std::exception& error) {
    std::cerr << "bench_sim: " << error.what() << "\n";
    return 1;
  }
  return 0;
}
