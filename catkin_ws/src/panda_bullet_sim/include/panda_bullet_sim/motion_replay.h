// Replays recorded rope motion in the simulator: reset to each recorded state, apply the recorded
// actions, compare with the recorded next states. What identify_sim_params (rope_learning_py)
// minimises over the rope's parameters.
//
// The motion file is plain text (written by rope_learning.sysid.motion), one sequence after the
// other:
//
//   rope_motion 1
//   sequence T LENGTH_M        (T actions, the rope's rest length in metres)
//   x0 y0 x1 y1 ... x64 y64    (T + 1 lines: the states before and after each action, metres)
//   NODE DX DY                 (T lines: the grasped state point and its planar displacement, m)
//
// Version 2 ("rope_motion 2") lets an action be the gripper path the arm took instead (from a
// trial's executor/action, rope_msgs/ExecutedAction): in place of its NODE DX DY line
//
//   path NODE DX DY K GRASP_S RELEASE_S [FROM_S UNTIL_S]
//   t x y z
//
// (the plan's action, K samples, when the gripper closed and opened, optionally the interval to
// replay, s: the observations before and after the action; then K lines: time s, TCP m, `table`).
//
// Such an action is replayed with RopeWorld::followPath, the others with applyAction.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include <rope_common/rope_state.h>
#include <Eigen/Core>

#include "panda_bullet_sim/rope_params.h"
#include "panda_bullet_sim/rope_world.h"

namespace panda_bullet_sim {

/// One recorded sequence: states[t + 1] is what action t did to states[t].
struct MotionSequence {
  double rope_length_m = 0.0;
  std::vector<rope_common::RopePoints> states;
  std::vector<int> nodes;
  std::vector<Eigen::Vector2d> deltas;
  /// Empty, or one per action: the path the arm took (an empty path: the scripted action).
  std::vector<GripperPath> paths;

  bool hasPath(std::size_t t) const { return t < paths.size() && !paths[t].empty(); }
};

/// Reads a motion file. Throws std::invalid_argument naming `name`, the line and what is wrong.
std::vector<MotionSequence> readMotion(std::istream& in, const std::string& name);

/// Writes sequences in the format readMotion reads (full double precision; version 2 where an
/// action has a path).
void writeMotion(std::ostream& out, const std::vector<MotionSequence>& sequences);

/// Deviation counted for a replay the simulator could not finish (the rope became unstable),
/// metres: far above any deviation of a finished replay of one short action.
constexpr double kFailedReplayDeviationM = 0.1;

struct ReplayResult {
  /// Mean over every recorded action of the mean point distance, metres, between the state the
  /// simulator reaches from the recorded state before it and the recorded state after it.
  double one_step_m = 0.0;
  /// Mean over windows of `horizon` consecutive actions (starting at t = 0, H, 2H, ... of each
  /// sequence) of the mean point distance after replaying the window's actions open loop from its
  /// first recorded state; NaN when no sequence has `horizon` actions.
  double horizon_m = 0.0;
  int transitions = 0;  ///< one-step replays
  int windows = 0;      ///< horizon replays
  int failed = 0;       ///< replays that ended unstable (counted as kFailedReplayDeviationM)
  int refused = 0;      ///< actions refused (target outside the workspace): the rope stays put
};

/// Replays every sequence with `params` (the rope length taken from each sequence, the rope laid
/// anywhere on the table); an action with a path follows it. horizon >= 1.
/// Throws std::invalid_argument for invalid parameters or a recorded state the simulator cannot
/// lay (outside the workspace), naming the sequence and step.
ReplayResult replayMotion(const std::vector<MotionSequence>& sequences, const RopeParams& params,
                          int horizon);

}  // namespace panda_bullet_sim
