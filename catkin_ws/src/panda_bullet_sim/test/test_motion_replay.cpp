// Tests of panda_bullet_sim/motion_replay.h: a recording made with some parameters replays with a
// small deviation under those parameters and a larger one under others; a recording driven along
// gripper paths replays along them (and not as scripted drags); malformed motion files are
// refused naming the line.
#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "panda_bullet_sim/motion_replay.h"
#include "panda_bullet_sim/rope_world.h"

namespace panda_bullet_sim {
namespace {

/// A path as the executor's: down from 5 cm onto state point `node` in 0.5 s, the grasp 0.1 s
/// later, a carry of 1.2 s that lifts by 2 cm on the way (smoothstep across, a sine up and down),
/// the release 0.2 s after it and a retreat up to 5 cm in 0.5 s; samples at 100 Hz from t0. The
/// interval replayed: from 0.4 s before the path until 1.5 s after it (no settling).
GripperPath executorLikePath(const RopeWorld& world, int node, const Eigen::Vector2d& delta,
                             double t0) {
  const Eigen::Vector3d at = world.nodePositions().row(node * (world.params().num_nodes - 1) / 64);
  GripperPath path;
  auto add = [&](double t, const Eigen::Vector3d& p) {
    path.time_s.push_back(t0 + t);
    path.tcp_m.push_back(p);
  };
  const Eigen::Vector3d high = at + Eigen::Vector3d(0, 0, 0.05);
  const Eigen::Vector3d target = at + Eigen::Vector3d(delta.x(), delta.y(), 0.0);
  for (int k = 0; k <= 50; ++k) add(0.01 * k, high + (at - high) * (k / 50.0));
  const double carry = 0.6;
  for (int k = 0; k <= 120; ++k) {
    const double u = k / 120.0, s = u * u * (3 - 2 * u);
    add(carry + 0.01 * k,
        at + s * (target - at) + Eigen::Vector3d(0, 0, 0.02 * std::sin(M_PI * u)));
  }
  const double retreat = carry + 1.2 + 0.2;
  for (int k = 1; k <= 50; ++k)
    add(retreat + 0.01 * k, target + Eigen::Vector3d(0, 0, 0.05 * k / 50.0));
  path.grasp_time_s = t0 + 0.55;
  path.release_time_s = t0 + carry + 1.2 + 0.1;
  path.from_s = t0 - 0.4;
  path.until_s = path.time_s.back() + 1.5;
  return path;
}

/// Two sequences of `steps` random actions made with `params`: the generator's scripted drags (as
/// generate_dataset makes them) or, with `along_paths`, executor-like gripper paths.
std::vector<MotionSequence> record(const RopeParams& params, int steps, bool along_paths = false) {
  std::vector<MotionSequence> sequences;
  std::mt19937_64 rng(along_paths ? 12 : 11);
  std::uniform_int_distribution<int> node(along_paths ? 2 : 0, along_paths ? 62 : 64);
  std::uniform_real_distribution<double> length(0.01, 0.03), angle(-M_PI, M_PI);
  for (int n = 0; n < 2; ++n) {
    RopeWorld world(params);
    world.resetRandom(rng);
    MotionSequence seq;
    seq.rope_length_m = params.length_m;
    seq.states.push_back(world.state());
    while (static_cast<int>(seq.nodes.size()) < steps) {
      const int i = node(rng);
      const double l = length(rng), a = angle(rng);
      const Eigen::Vector2d delta(l * std::cos(a), l * std::sin(a));
      if (along_paths) {
        seq.paths.push_back(executorLikePath(world, i, delta, 10.0 * seq.nodes.size()));
        const ActionReport report = world.followPath(seq.paths.back());
        EXPECT_EQ(report.sim_node, i * (params.num_nodes - 1) / 64);
      } else {
        try {
          world.applyAction(i, delta);
        } catch (const std::invalid_argument&) {
          continue;
        }
      }
      seq.nodes.push_back(i);
      seq.deltas.push_back(delta);
      seq.states.push_back(world.state());
    }
    sequences.push_back(seq);
  }
  return sequences;
}

TEST(MotionReplay, TheRecordingsOwnParametersReproduceIt) {
  RopeParams hidden;
  hidden.bending_stiffness_nm2 = 1.5e-3;
  hidden.friction_coefficient = 0.3;
  const auto recorded = record(hidden, 4);
  // Through the file format, as identify_sim_params hands it over.
  std::stringstream file;
  writeMotion(file, recorded);
  const auto sequences = readMotion(file, "test");
  ASSERT_EQ(sequences.size(), 2u);
  ASSERT_EQ(sequences[1].states.size(), 5u);

  const ReplayResult own = replayMotion(sequences, hidden, 2);
  const ReplayResult other = replayMotion(sequences, RopeParams(), 2);
  std::printf("one-step %.3f / %.3f mm, 2-step %.3f / %.3f mm (own / default parameters)\n",
              1000 * own.one_step_m, 1000 * other.one_step_m, 1000 * own.horizon_m,
              1000 * other.horizon_m);
  EXPECT_EQ(own.transitions, 8);
  EXPECT_EQ(own.windows, 4);
  EXPECT_EQ(own.failed, 0);
  EXPECT_LT(own.one_step_m, 0.001);
  EXPECT_GT(other.one_step_m, 3 * own.one_step_m);
  EXPECT_GT(other.horizon_m, 3 * own.horizon_m);
}

TEST(MotionReplay, ARecordingMadeAlongGripperPathsReplaysAlongThem) {
  RopeParams hidden;
  hidden.bending_stiffness_nm2 = 1.5e-3;
  hidden.friction_coefficient = 0.3;
  hidden.damping_per_s = 5.0;
  const auto recorded = record(hidden, 3, /*along_paths=*/true);
  std::stringstream file;
  writeMotion(file, recorded);
  EXPECT_EQ(file.str().rfind("rope_motion 2\n", 0), 0u);
  const auto sequences = readMotion(file, "test");
  ASSERT_EQ(sequences.size(), 2u);
  for (std::size_t t = 0; t < 3; ++t) {
    ASSERT_TRUE(sequences[1].hasPath(t));
    EXPECT_EQ(sequences[1].paths[t].time_s, recorded[1].paths[t].time_s);
    EXPECT_EQ(sequences[1].paths[t].tcp_m, recorded[1].paths[t].tcp_m);
    EXPECT_EQ(sequences[1].paths[t].release_time_s, recorded[1].paths[t].release_time_s);
    EXPECT_EQ(sequences[1].paths[t].until_s, recorded[1].paths[t].until_s);
  }
  // The same actions replayed as the generator's scripted drags.
  auto scripted = sequences;
  for (MotionSequence& seq : scripted) seq.paths.clear();

  const ReplayResult own = replayMotion(sequences, hidden, 3);
  const ReplayResult as_drags = replayMotion(scripted, hidden, 3);
  const ReplayResult other = replayMotion(sequences, RopeParams(), 3);
  std::printf("one-step %.3f mm along the paths, %.3f as scripted drags, %.3f with the defaults\n",
              1000 * own.one_step_m, 1000 * as_drags.one_step_m, 1000 * other.one_step_m);
  EXPECT_EQ(own.failed, 0);
  EXPECT_LT(own.one_step_m, 0.001);
  EXPECT_GT(as_drags.one_step_m, 2 * own.one_step_m);
  EXPECT_GT(other.one_step_m, 2 * own.one_step_m);
}

TEST(MotionReplay, AGripperPathIsInterpolatedAndChecked) {
  GripperPath path;
  path.time_s = {1.0, 2.0, 4.0};
  path.tcp_m = {Eigen::Vector3d(0, 0, 0.1), Eigen::Vector3d(0.1, 0, 0.0),
                Eigen::Vector3d(0.1, 0.2, 0.0)};
  path.grasp_time_s = 2.0;
  path.release_time_s = 4.0;
  EXPECT_NO_THROW(path.validate());
  EXPECT_LT((path.at(0.0) - path.tcp_m[0]).norm(), 1e-15);
  EXPECT_LT((path.at(1.5) - Eigen::Vector3d(0.05, 0, 0.05)).norm(), 1e-15);
  EXPECT_LT((path.at(3.0) - Eigen::Vector3d(0.1, 0.1, 0.0)).norm(), 1e-15);
  EXPECT_LT((path.at(9.0) - path.tcp_m[2]).norm(), 1e-15);
  auto refused = [](GripperPath p) {
    try {
      p.validate();
    } catch (const std::invalid_argument& error) {
      return std::string(error.what());
    }
    return std::string("accepted");
  };
  GripperPath bad = path;
  bad.time_s[2] = 2.0;
  EXPECT_NE(refused(bad).find("time 2 is 2 s, not after time 1"), std::string::npos);
  bad = path;
  bad.release_time_s = 1.5;
  EXPECT_NE(refused(bad).find("grasp at 2 s and release at 1.5 s"), std::string::npos);
  bad = path;
  bad.tcp_m.pop_back();
  EXPECT_NE(refused(bad).find("3 times but 2 positions"), std::string::npos);
  bad = path;
  bad.from_s = 1.5;
  EXPECT_NE(refused(bad).find("replays 1.5..nan s, expected from at most 1 s until at least 4 s"),
            std::string::npos);
  bad = path;
  bad.from_s = 0.0;
  bad.until_s = 3.0;
  EXPECT_NE(refused(bad).find("replays 0..3 s"), std::string::npos);
  bad.until_s = 5.0;
  EXPECT_NO_THROW(bad.validate());
  bad = path;
  bad.tcp_m[1].x() = std::nan("");
  EXPECT_NE(refused(bad).find("sample 1 is not finite"), std::string::npos);
}

TEST(MotionReplay, MalformedFilesNameTheLine) {
  auto refused = [](const std::string& text) {
    std::istringstream in(text);
    try {
      readMotion(in, "m.txt");
    } catch (const std::invalid_argument& error) {
      return std::string(error.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(refused("motion 1\n").find("m.txt:1: expected the header"), std::string::npos);
  EXPECT_NE(refused("rope_motion 1\n").find("no sequences"), std::string::npos);
  EXPECT_NE(refused("rope_motion 1\nsequence 1 1.0\n0 0\n").find("m.txt:3: state 0 has fewer"),
            std::string::npos);
  std::string state;
  for (int i = 0; i < 65; ++i) state += "0.01 0.02 ";
  EXPECT_NE(refused("rope_motion 1\nsequence 1 0.8\n" + state + "\n" + state + "\n70 0.01 0\n")
                .find("m.txt:5: action 0 grasps node 70, expected 0..64"),
            std::string::npos);
  EXPECT_NE(refused("rope_motion 1\nsequence 1 -2\n").find("rope length is -2"), std::string::npos);
  // Paths: only in version 2, with their samples, in order.
  const std::string head = "sequence 1 0.8\n" + state + "\n" + state + "\n";
  EXPECT_NE(refused("rope_motion 1\n" + head + "path 3 0.01 0 2 0 1\n")
                .find("m.txt:5: expected action 0 as 'NODE DX DY'"),
            std::string::npos);
  EXPECT_NE(refused("rope_motion 3\n").find("'rope_motion 1' or 'rope_motion 2'"),
            std::string::npos);
  EXPECT_NE(refused("rope_motion 2\n" + head + "path 3 0.01 0 1 0 1\n0 0 0 0\n")
                .find("m.txt:5: action 0's path has 1 samples, expected >= 2"),
            std::string::npos);
  EXPECT_NE(refused("rope_motion 2\n" + head + "path 3 0.01 0 2 0 1\n0 0 0 0\n")
                .find("expected sample 1 of action 0's path as 't x y z'"),
            std::string::npos);
  EXPECT_NE(refused("rope_motion 2\n" + head + "path 3 0.01 0 2 0 1\n1 0 0 0\n0 0 0 0\n")
                .find("m.txt:7: action 0: gripper path: time 1 is 0 s, not after time 0"),
            std::string::npos);
  EXPECT_EQ(refused("rope_motion 2\n" + head + "path 3 0.01 0 2 0 1\n0 0 0 0\n1 0 0 0\n"),
            "accepted");
  EXPECT_EQ(refused("rope_motion 2\n" + head + "path 3 0.01 0 2 0 1 -1 3\n0 0 0 0\n1 0 0 0\n"),
            "accepted");
  EXPECT_NE(refused("rope_motion 2\n" + head + "path 3 0.01 0 2 0 1 -1\n")
                .find("as 'path NODE DX DY K GRASP_S RELEASE_S [FROM_S UNTIL_S]'"),
            std::string::npos);
  EXPECT_NE(refused("rope_motion 2\n" + head + "path 3 0.01 0 2 0 1 x\n").find("m.txt:5:"),
            std::string::npos);
  EXPECT_NE(refused("rope_motion 2\n" + head + "path 3 0.01 0 2 0 1 0.5 3\n0 0 0 0\n1 0 0 0\n")
                .find("action 0: gripper path: replays 0.5..3 s"),
            std::string::npos);
  EXPECT_EQ(refused("rope_motion 2\n" + head + "3 0.01 0\n"), "accepted");
}

TEST(MotionReplay, ABadHorizonIsRefused) {
  EXPECT_THROW(replayMotion({}, RopeParams(), 0), std::invalid_argument);
}

}  // namespace
}  // namespace panda_bullet_sim
