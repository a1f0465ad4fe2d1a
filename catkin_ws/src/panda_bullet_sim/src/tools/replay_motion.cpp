// replay_motion: how well the simulator, with given rope parameters, reproduces recorded motion.
//
//   rosrun panda_bullet_sim replay_motion --motion FILE [--horizon H] [--params FILE]
//                                         [--set key=value ...] [--json]
//   rosrun panda_bullet_sim replay_motion --check [--params FILE] [--set key=value ...]
//
// Resets the rope to every recorded state, applies the recorded action (a scripted drag, or the
// recorded gripper path where the file has one) and compares the result
// with the recorded next state (the one-step deviation), and replays windows of H actions open
// loop (the horizon deviation); both are mean point distances in metres (motion_replay.h). The
// motion file is what rope_learning's identify_sim_params writes (format in motion_replay.h).
// Exit status 2 for bad arguments or parameters, 1 for an unreadable motion file or a state the
// simulator cannot lay. --check only loads and validates the parameters: it prints them all as
// YAML (exit 0), or exits 2 with the message naming the key and the value.
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <string>
#include <vector>

#include <ros/package.h>

#include "panda_bullet_sim/motion_replay.h"

namespace {

int usage(const std::string& error) {
  std::cerr << "replay_motion: " << error << "\n"
            << "usage: replay_motion --motion FILE [--horizon H] [--params FILE] "
               "[--set key=value ...] [--json]\n"
               "       replay_motion --check [--params FILE] [--set key=value ...]\n";
  return 2;
}

std::string number(double value) {
  if (!std::isfinite(value)) return "null";
  std::ostringstream out;
  out << std::setprecision(9) << value;
  return out.str();
}

}  // namespace

int main(int argc, char** argv) {
  std::string params_file = ros::package::getPath("panda_bullet_sim") + "/config/rope.yaml";
  std::string motion_file;
  std::vector<std::string> overrides;
  int horizon = 10;
  bool json = false, check = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--motion" && has_value) {
      motion_file = argv[++i];
    } else if (arg == "--horizon" && has_value) {
      const std::string text = argv[++i];
      try {
        std::size_t used = 0;
        horizon = std::stoi(text, &used);
        if (used != text.size()) throw std::invalid_argument(text);
      } catch (const std::exception&) {
        return usage("--horizon is '" + text + "', expected an integer >= 1");
      }
      if (horizon < 1) return usage("--horizon is " + text + ", expected an integer >= 1");
    } else if (arg == "--params" && has_value) {
      params_file = argv[++i];
    } else if (arg == "--set" && has_value) {
      overrides.push_back(argv[++i]);
    } else if (arg == "--json") {
      json = true;
    } else if (arg == "--check") {
      check = true;
    } else {
      return usage("unknown or incomplete argument '" + arg + "'");
    }
  }
  if (motion_file.empty() && !check) return usage("--motion is required");
  panda_bullet_sim::RopeParams params;
  try {
    params = panda_bullet_sim::loadRopeParams(params_file, overrides);
  } catch (const std::exception& error) {
    std::cerr << "replay_motion: " << error.what() << "\n";
    return 2;
  }
  if (check) {
    std::cout << params.toYaml();
    return 0;
  }
  try {
    std::ifstream in(motion_file);
    if (!in) throw std::invalid_argument(motion_file + ": cannot be opened");
    const auto sequences = panda_bullet_sim::readMotion(in, motion_file);
    const auto start = std::chrono::steady_clock::now();
    const auto result = panda_bullet_sim::replayMotion(sequences, params, horizon);
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (json) {
      std::cout << "{\"one_step_m\": " << number(result.one_step_m)
                << ", \"horizon_m\": " << number(result.horizon_m) << ", \"horizon\": " << horizon
                << ", \"transitions\": " << result.transitions
                << ", \"windows\": " << result.windows << ", \"failed\": " << result.failed
                << ", \"refused\": " << result.refused << ", \"wall_s\": " << number(wall_s)
                << "}\n";
    } else {
      std::cout << std::setprecision(4) << "one-step deviation " << 1000 * result.one_step_m
                << " mm over " << result.transitions << " actions; " << horizon
                << "-step deviation " << 1000 * result.horizon_m << " mm over " << result.windows
                << " windows; " << result.failed << " unstable, " << result.refused << " refused; "
                << wall_s << " s\n";
    }
  } catch (const std::exception& error) {
    std::cerr << "replay_motion: " << error.what() << "\n";
    return 1;
  }
  return 0;
}
