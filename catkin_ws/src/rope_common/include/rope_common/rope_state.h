// The rope state convention (DESIGN.md): 65 ordered points, x and y in metres, frame `table`.
#pragma once

#include <Eigen/Core>

namespace rope_common {

/// Points in a rope state (64 segments; node 0 is one end).
constexpr int kNumRopePoints = 65;
/// The frame every rope state is expressed in.
inline constexpr const char* kTableFrame = "table";

/// A rope state: row i is point i, columns x and y in metres, frame `table`.
using RopePoints = Eigen::Matrix<double, kNumRopePoints, 2>;

}  // namespace rope_common
