// reachable_points: which table points the executor can grasp at, the test the planners use.
//
//   rosrun rope_mpc reachable_points [--base-x M] [--base-y M] [--base-yaw RAD] < POINTS
//
// POINTS: one "x y" pair per line (metres, frame `table`). Prints one line per point, 1 where
// ActionExecutor::reachable says the TCP can point down at it at grasp and at approach height
// (default ExecutorParams, panda_link0 at (base-x, base-y) turned by base-yaw: by default the
// simulator's -0.5, 0, 0), else 0; then a last line "all 1" or "all 0". The manipulation
// experiment keeps start/goal pairs whose every point is reachable. Exit 2 on bad input, naming
// the line.
#include <cmath>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "rope_mpc/action_executor.h"

int main(int argc, char** argv) {
  double base_x = -0.5, base_y = 0.0, base_yaw = 0.0;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    double* target = arg == "--base-x"     ? &base_x
                     : arg == "--base-y"   ? &base_y
                     : arg == "--base-yaw" ? &base_yaw
                                           : nullptr;
    if (!target || i + 1 >= argc) {
      std::cerr << "usage: reachable_points [--base-x M] [--base-y M] [--base-yaw RAD] < POINTS\n"
                << "unknown or incomplete argument '" << arg << "'\n";
      return 2;
    }
    try {
      *target = std::stod(argv[++i]);
    } catch (const std::exception&) {
      std::cerr << "reachable_points: " << arg << " is '" << argv[i] << "', expected a number\n";
      return 2;
    }
  }
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() << base_x, base_y, 0.0;
  base.linear() = Eigen::AngleAxisd(base_yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const rope_mpc::ActionExecutor executor(panda_model::PandaKinematics(base),
                                          rope_mpc::ExecutorParams{});
  std::string line;
  int number = 0;
  bool all = true;
  while (std::getline(std::cin, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream in(line);
    double x = NAN, y = NAN;
    std::string rest;
    if (!(in >> x >> y) || (in >> rest) || !std::isfinite(x) || !std::isfinite(y)) {
      std::cerr << "reachable_points: line " << number << " is '" << line
                << "', expected two finite numbers (x y in metres)\n";
      return 2;
    }
    const bool ok = executor.reachable(Eigen::Vector2d(x, y));
    all = all && ok;
    std::cout << (ok ? 1 : 0) << "\n";
  }
  std::cout << "all " << (all ? 1 : 0) << "\n";
  return 0;
}
