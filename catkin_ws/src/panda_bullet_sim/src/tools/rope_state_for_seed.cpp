// rope_state_for_seed: the settled rope that sim_node's /sim/reset lays for a seed, as JSON.
//
//   rosrun panda_bullet_sim rope_state_for_seed --seed S [--near-seed N --radius-m R]
//                                               [--params FILE] [--set key=value ...]
//
// Prints {"seed": S, "points_m": [[x, y], ... 65]} (metres, frame `table`): the random b-spline
// rope of the rope's length that RopeWorld::resetRandom draws from mt19937_64(S), settled on the
// table, exactly what sim_node shows after a reset with that seed and the same parameters. Goals
// for trials and experiments come from here (scripts/set_goal --seed).
//
// With --near-seed N --radius-m R: a rope near the one of seed N instead (RopeWorld::
// resetRandomNear: seed N's control points each moved by up to R metres, drawn from seed S),
// settled; the JSON then also has "near_seed" and "radius_m". The manipulation experiment's goals.
#include <iomanip>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <ros/package.h>

#include "panda_bullet_sim/rope_world.h"

int main(int argc, char** argv) {
  std::string params_file = ros::package::getPath("panda_bullet_sim") + "/config/rope.yaml";
  std::vector<std::string> overrides;
  long long seed = -1;
  long long near_seed = -1;
  double radius_m = -1.0;
  bool near_given = false, radius_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--seed" && has_value) {
      try {
        seed = std::stoll(argv[++i]);
      } catch (const std::exception&) {
        std::cerr << "rope_state_for_seed: --seed is '" << argv[i] << "', expected an integer\n";
        return 2;
      }
    } else if (arg == "--near-seed" && has_value) {
      try {
        near_seed = std::stoll(argv[++i]);
        near_given = true;
      } catch (const std::exception&) {
        std::cerr << "rope_state_for_seed: --near-seed is '" << argv[i]
                  << "', expected an integer\n";
        return 2;
      }
    } else if (arg == "--radius-m" && has_value) {
      try {
        radius_m = std::stod(argv[++i]);
        radius_given = true;
      } catch (const std::exception&) {
        std::cerr << "rope_state_for_seed: --radius-m is '" << argv[i] << "', expected metres\n";
        return 2;
      }
    } else if (arg == "--params" && has_value) {
      params_file = argv[++i];
    } else if (arg == "--set" && has_value) {
      overrides.push_back(argv[++i]);
    } else {
      std::cerr
          << "usage: rope_state_for_seed --seed S [--near-seed N --radius-m R] [--params FILE] "
             "[--set key=value ...]\n"
          << "unknown or incomplete argument '" << arg << "'\n";
      return 2;
    }
  }
  if (seed < 0 || seed > 4294967295LL) {
    std::cerr << "rope_state_for_seed: --seed is required, 0 .. 4294967295\n";
    return 2;
  }
  const bool near = near_given || radius_given;
  if (near && (!near_given || !radius_given || near_seed < 0 || near_seed > 4294967295LL ||
               !(radius_m >= 0.0 && radius_m <= 1.0))) {
    std::cerr << "rope_state_for_seed: --near-seed (0 .. 4294967295) and --radius-m (0 .. 1 m) go "
                 "together; got --near-seed "
              << near_seed << " --radius-m " << radius_m << "\n";
    return 2;
  }
  try {
    const panda_bullet_sim::RopeParams params =
        panda_bullet_sim::loadRopeParams(params_file, overrides);
    panda_bullet_sim::RopeWorld world(params);
    std::mt19937_64 rng(static_cast<std::uint64_t>(seed));
    if (near) {
      std::mt19937_64 start_rng(static_cast<std::uint64_t>(near_seed));
      world.resetRandomNear(start_rng, rng, radius_m);
    } else {
      world.resetRandom(rng);
    }
    const rope_common::RopePoints state = world.state();
    std::cout << std::setprecision(9) << "{\"seed\": " << seed;
    if (near) std::cout << ", \"near_seed\": " << near_seed << ", \"radius_m\": " << radius_m;
    std::cout << ", \"points_m\": [";
    for (int i = 0; i < state.rows(); ++i)
      std::cout << (i ? ", " : "") << "[" << state(i, 0) << ", " << state(i, 1) << "]";
    std::cout << "]}\n";
  } catch (const std::exception& error) {
    std::cerr << "rope_state_for_seed: " << error.what() << "\n";
    return 1;
  }
  return 0;
}
