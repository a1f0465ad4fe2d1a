// bench_sim: simulated actions per second on one core, wall milliseconds per action, and
// milliseconds per rendered frame for both cameras in both domains. Side by side in the same run
// (interleaved in chunks of 25 actions, against the machine's noise), the same actions on the same
// rope without its own mechanics (no bending, no Coulomb friction, one Bullet step per time step):
// what Bullet alone costs, and so what the bending and friction forces and their sub-steps cost.
//   rosrun panda_bullet_sim bench_sim [--actions N] [--frames F] [--seed S] [--params FILE]
//       [--set k=v]... [--json]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "panda_bullet_sim/camera_renderer.h"
#include "panda_bullet_sim/rope_world.h"
#include "panda_bullet_sim/sim_config.h"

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
  int frames = 20;
  unsigned long seed = 0;
  bool json = false;
  std::string params_file;
  std::vector<std::string> overrides;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
    if (arg == "--actions")
      actions = std::atoi(value().c_str());
    else if (arg == "--frames")
      frames = std::atoi(value().c_str());
    else if (arg == "--seed")
      seed = std::stoul(value());
    else if (arg == "--params")
      params_file = value();
    else if (arg == "--set")
      overrides.push_back(value());
    else if (arg == "--json")
      json = true;
    else
      return usage(("unknown argument " + arg).c_str());
  }
  if (actions < 1) return usage("--actions must be at least 1");
  if (frames < 1) return usage("--frames must be at least 1");
  try {
    const auto params = panda_bullet_sim::loadRopeParams(params_file, overrides);
    panda_bullet_sim::RopeParams bullet_only = params;
    bullet_only.bending_stiffness_nm2 = 0.0;
    bullet_only.friction_coefficient = 0.0;
    bullet_only.substeps = 1;
    // Each world draws its actions from its own generator with the same seed.
    struct Run {
      std::mt19937_64 rng;
      panda_bullet_sim::RopeWorld world;
      double wall_s = 0.0, sim_s = 0.0;
      int done = 0, steps = 0, settled = 0;
    };
    Run runs[2] = {{std::mt19937_64(seed), panda_bullet_sim::RopeWorld(params)},
                   {std::mt19937_64(seed), panda_bullet_sim::RopeWorld(bullet_only)}};
    std::uniform_int_distribution<int> node(0, 64);
    std::uniform_real_distribution<double> length(0.01, 0.03), angle(-M_PI, M_PI);
    for (Run& run : runs) run.world.resetRandom(run.rng);
    constexpr int kChunk = 25;
    while (runs[0].done < actions) {
      for (Run& run : runs) {
        const int target = std::min(actions, run.done + kChunk);
        const auto start = std::chrono::steady_clock::now();
        while (run.done < target) {
          const double l = length(run.rng), t = angle(run.rng);
          const int i = node(run.rng);
          try {
            const auto report = run.world.applyAction(i, {l * std::cos(t), l * std::sin(t)});
            run.sim_s += report.simulated_s;
            run.steps += report.steps;
            run.settled += report.settled;
            ++run.done;
          } catch (const std::invalid_argument&) {
            // would leave the workspace: drawn again
          }
        }
        run.wall_s +=
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      }
    }
    const double wall_s = runs[0].wall_s, sim_s = runs[0].sim_s;
    const int steps = runs[0].steps, settled = runs[0].settled;
    const double per_s = actions / wall_s, baseline_per_s = actions / runs[1].wall_s;
    panda_bullet_sim::RopeWorld& world = runs[0].world;
    std::mt19937_64 rng(seed);

    // Rendering: the current rope, the arm drawn, each camera and domain `frames` times.
    const panda_bullet_sim::PandaKinematics kinematics(panda_bullet_sim::defaultBaseInTable());
    const panda_bullet_sim::CameraRenderer renderer(rope_common::TopDownCamera(params.workspace_m),
                                                    params.radius_m, kinematics);
    const auto camera = panda_bullet_sim::defaultPerspectiveCamera();
    const auto nodes = world.nodePositions();
    const auto q = panda_bullet_sim::PandaLimits::ready();
    double ms[2][2];  // [topdown, perspective][plain, real]
    for (int domain = 0; domain < 2; ++domain) {
      panda_bullet_sim::Appearance look =
          domain == 0 ? panda_bullet_sim::Appearance::plain()
                      : panda_bullet_sim::Appearance::randomReal(rng, params.workspace_m);
      look.draw_arm = true;
      for (int view = 0; view < 2; ++view) {
        const auto t0 = std::chrono::steady_clock::now();
        for (int f = 0; f < frames; ++f) {
          if (view == 0)
            renderer.renderTopDown(nodes, look, q, rng);
          else
            renderer.renderPerspective(nodes, look, q, camera, rng);
        }
        ms[view][domain] =
            1000.0 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
            frames;
      }
    }
    if (json) {
      std::printf(
          "{\"actions\": %d, \"wall_s\": %.4f, \"actions_per_s\": %.2f, \"ms_per_action\": %.3f, "
          "\"sim_s_per_action\": %.4f, \"steps_per_action\": %.1f, \"settled_fraction\": %.3f, "
          "\"us_per_step\": %.2f, \"num_nodes\": %d, \"substeps\": %d, "
          "\"bullet_only_actions_per_s\": %.2f, \"bullet_only_ratio\": %.3f, "
          "\"ms_per_frame_topdown_plain\": %.2f, "
          "\"ms_per_frame_topdown_real\": %.2f, \"ms_per_frame_perspective_plain\": %.2f, "
          "\"ms_per_frame_perspective_real\": %.2f}\n",
          actions, wall_s, per_s, 1000.0 * wall_s / actions, sim_s / actions,
          static_cast<double>(steps) / actions, static_cast<double>(settled) / actions,
          1e6 * wall_s / steps, params.num_nodes, params.substeps, baseline_per_s,
          baseline_per_s / per_s, ms[0][0], ms[0][1], ms[1][0], ms[1][1]);
    } else {
      std::printf("%d actions in %.2f s: %.1f actions/s, %.2f ms per action\n", actions, wall_s,
                  per_s, 1000.0 * wall_s / actions);
      std::printf(
          "Bullet alone (no bending, no friction, 1 step per time step), the same actions: "
          "%.1f actions/s, %.2f times as fast (the rope's own mechanics and %d sub-steps cost "
          "that)\n",
          baseline_per_s, baseline_per_s / per_s, params.substeps);
      std::printf(
          "%.3f simulated s and %.0f steps per action (%.1f us per step), %.0f %% settled\n",
          sim_s / actions, static_cast<double>(steps) / actions, 1e6 * wall_s / steps,
          100.0 * settled / actions);
      std::printf(
          "ms per frame: top-down 224 x 224 %.2f (plain) %.2f (real); perspective 640 x 480 "
          "%.2f (plain) %.2f (real)\n",
          ms[0][0], ms[0][1], ms[1][0], ms[1][1]);
    }
  } catch (const std::exception& error) {
    std::cerr << "bench_sim: " << error.what() << "\n";
    return 1;
  }
  return 0;
}
