#include "panda_bullet_sim/motion_replay.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <istream>
#include <limits>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include "panda_bullet_sim/rope_world.h"

namespace panda_bullet_sim {

namespace {

constexpr int kPoints = rope_common::kNumRopePoints;

class LineReader {
 public:
  LineReader(std::istream& in, const std::string& name) : in_(in), name_(name) {}

  /// The next non-empty line, split into words; false at the end of the file.
  bool next(std::istringstream& words) {
    std::string line;
    while (std::getline(in_, line)) {
      ++number_;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      words.clear();
      words.str(line);
      return true;
    }
    return false;
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw std::invalid_argument(name_ + ":" + std::to_string(number_) + ": " + what);
  }

 private:
  std::istream& in_;
  std::string name_;
  int number_ = 0;
};

bool atEnd(std::istringstream& words) {
  std::string rest;
  return !(words >> rest);
}

double meanDistance(const rope_common::RopePoints& a, const rope_common::RopePoints& b) {
  return (a - b).rowwise().norm().mean();
}

}  // namespace

std::vector<MotionSequence> readMotion(std::istream& in, const std::string& name) {
  LineReader reader(in, name);
  std::istringstream words;
  std::string magic;
  int version = 0;
  if (!reader.next(words) || !(words >> magic >> version) || magic != "rope_motion" ||
      (version != 1 && version != 2))
    reader.fail("expected the header 'rope_motion 1' or 'rope_motion 2'");
  std::vector<MotionSequence> sequences;
  while (reader.next(words)) {
    std::string word;
    int steps = 0;
    MotionSequence seq;
    if (!(words >> word >> steps >> seq.rope_length_m) || word != "sequence" || !atEnd(words))
      reader.fail("expected 'sequence T LENGTH_M'");
    if (steps < 1) reader.fail("sequence has " + std::to_string(steps) + " actions, expected >= 1");
    if (!(seq.rope_length_m > 0.0) || !std::isfinite(seq.rope_length_m))
      reader.fail("rope length is " + std::to_string(seq.rope_length_m) + " m, expected > 0");
    for (int t = 0; t <= steps; ++t) {
      if (!reader.next(words)) reader.fail("the file ends inside a sequence's states");
      rope_common::RopePoints state;
      for (int i = 0; i < kPoints; ++i)
        if (!(words >> state(i, 0) >> state(i, 1)))
          reader.fail("state " + std::to_string(t) + " has fewer than 65 points (x y)");
      if (!atEnd(words)) reader.fail("state " + std::to_string(t) + " has more than 65 points");
      if (!state.allFinite()) reader.fail("state " + std::to_string(t) + " is not finite");
      seq.states.push_back(state);
    }
    for (int t = 0; t < steps; ++t) {
      int node = -1;
      Eigen::Vector2d delta;
      const std::string expected = version == 1 ? "'NODE DX DY'" : "'NODE DX DY' or 'path ...'";
      std::string first;
      if (!reader.next(words) || !(words >> first))
        reader.fail("expected action " + std::to_string(t) + " as " + expected);
      const bool path = version == 2 && first == "path";
      std::istringstream node_word(path ? std::string() : first);
      int samples = 0;
      GripperPath gripper;
      bool read = (path ? words >> node : node_word >> node) && atEnd(node_word) &&
                  words >> delta.x() >> delta.y();
      if (read && path) {
        read =
            static_cast<bool>(words >> samples >> gripper.grasp_time_s >> gripper.release_time_s);
        double from = 0.0, until = 0.0;
        if (read && words >> from) {
          read = static_cast<bool>(words >> until);
          gripper.from_s = from;
          gripper.until_s = until;
        } else if (read) {
          words.clear();  // no interval: what follows must be the line's end
        }
      }
      if (!read || !atEnd(words))
        reader.fail("expected action " + std::to_string(t) + " as " +
                    (path ? std::string("'path NODE DX DY K GRASP_S RELEASE_S [FROM_S UNTIL_S]'")
                          : expected));
      if (node < 0 || node >= kPoints)
        reader.fail("action " + std::to_string(t) + " grasps node " + std::to_string(node) +
                    ", expected 0..64");
      if (!delta.allFinite()) reader.fail("action " + std::to_string(t) + " is not finite");
      if (path) {
        if (samples < 2)
          reader.fail("action " + std::to_string(t) + "'s path has " + std::to_string(samples) +
                      " samples, expected >= 2");
        for (int k = 0; k < samples; ++k) {
          Eigen::Vector3d tcp;
          double time = 0.0;
          if (!reader.next(words) || !(words >> time >> tcp.x() >> tcp.y() >> tcp.z()) ||
              !atEnd(words))
            reader.fail("expected sample " + std::to_string(k) + " of action " + std::to_string(t) +
                        "'s path as 't x y z'");
          gripper.time_s.push_back(time);
          gripper.tcp_m.push_back(tcp);
        }
        try {
          gripper.validate();
        } catch (const std::invalid_argument& error) {
          reader.fail("action " + std::to_string(t) + ": " + error.what());
        }
        seq.paths.resize(static_cast<std::size_t>(steps));
        seq.paths[static_cast<std::size_t>(t)] = std::move(gripper);
      }
      seq.nodes.push_back(node);
      seq.deltas.push_back(delta);
    }
    sequences.push_back(std::move(seq));
  }
  if (sequences.empty()) reader.fail("no sequences");
  return sequences;
}

void writeMotion(std::ostream& out, const std::vector<MotionSequence>& sequences) {
  bool paths = false;
  for (const MotionSequence& seq : sequences)
    for (std::size_t t = 0; t < seq.nodes.size(); ++t) paths = paths || seq.hasPath(t);
  out << "rope_motion " << (paths ? 2 : 1) << "\n"
      << std::setprecision(std::numeric_limits<double>::max_digits10);
  for (const MotionSequence& seq : sequences) {
    out << "sequence " << seq.nodes.size() << " " << seq.rope_length_m << "\n";
    for (const rope_common::RopePoints& state : seq.states) {
      for (int i = 0; i < kPoints; ++i) out << (i ? " " : "") << state(i, 0) << " " << state(i, 1);
      out << "\n";
    }
    for (std::size_t t = 0; t < seq.nodes.size(); ++t) {
      if (seq.hasPath(t)) out << "path ";
      out << seq.nodes[t] << " " << seq.deltas[t].x() << " " << seq.deltas[t].y();
      if (!seq.hasPath(t)) {
        out << "\n";
        continue;
      }
      const GripperPath& path = seq.paths[t];
      out << " " << path.time_s.size() << " " << path.grasp_time_s << " " << path.release_time_s;
      if (!std::isnan(path.from_s) || !std::isnan(path.until_s))
        out << " " << path.from_s << " " << path.until_s;
      out << "\n";
      for (std::size_t k = 0; k < path.time_s.size(); ++k)
        out << path.time_s[k] << " " << path.tcp_m[k].x() << " " << path.tcp_m[k].y() << " "
            << path.tcp_m[k].z() << "\n";
    }
  }
}

ReplayResult replayMotion(const std::vector<MotionSequence>& sequences, const RopeParams& params,
                          int horizon) {
  if (horizon < 1)
    throw std::invalid_argument("horizon is " + std::to_string(horizon) + ", expected >= 1");
  if (sequences.empty()) throw std::invalid_argument("no sequences to replay");
  ReplayResult result;
  double one_step_sum = 0.0, horizon_sum = 0.0;
  for (std::size_t n = 0; n < sequences.size(); ++n) {
    const MotionSequence& seq = sequences[n];
    RopeParams rope = params;
    rope.length_m = seq.rope_length_m;
    // Recorded ropes may reach past the workspace (a drag near its edge): lay them anywhere on
    // the table; the recorded actions were checked against the workspace when they were made.
    rope.workspace_m = std::max(rope.workspace_m, rope.table_size_m);
    RopeWorld world(rope);
    const int steps = static_cast<int>(seq.nodes.size());
    auto lay = [&](int t) {
      try {
        world.reset(rope_common::Polyline(seq.states[t]), /*settle=*/false);
      } catch (const std::invalid_argument& error) {
        throw std::invalid_argument("sequence " + std::to_string(n) + ", state " +
                                    std::to_string(t) + ": " + error.what());
      }
    };
    // Replays actions first..first+count-1 from the recorded state `first`; returns the
    // deviation after the first action and after the last (both kFailedReplayDeviationM when
    // the rope became unstable before them).
    auto replay = [&](int first, int count) {
      lay(first);
      double after_first = kFailedReplayDeviationM;
      for (int t = first; t < first + count; ++t) {
        try {
          if (seq.hasPath(static_cast<std::size_t>(t)))
            world.followPath(seq.paths[static_cast<std::size_t>(t)]);
          else
            world.applyAction(seq.nodes[t], seq.deltas[t]);
        } catch (const RopeInstabilityError&) {
          ++result.failed;
          return std::make_pair(after_first, kFailedReplayDeviationM);
        } catch (const std::invalid_argument&) {
          ++result.refused;  // drifted so far that the target left the workspace
        }
        if (t == first) after_first = meanDistance(world.state(), seq.states[t + 1]);
      }
      return std::make_pair(after_first, meanDistance(world.state(), seq.states[first + count]));
    };
    for (int t = 0; t < steps; ++t) {
      const bool window = horizon > 1 && t % horizon == 0 && t + horizon <= steps;
      const auto [one, last] = replay(t, window ? horizon : 1);
      one_step_sum += one;
      ++result.transitions;
      if (window) {
        horizon_sum += last;
        ++result.windows;
      } else if (horizon == 1) {
        horizon_sum += one;
        ++result.windows;
      }
    }
  }
  result.one_step_m = one_step_sum / result.transitions;
  result.horizon_m =
      result.windows ? horizon_sum / result.windows : std::numeric_limits<double>::quiet_NaN();
  return result;
}

}  // namespace panda_bullet_sim
