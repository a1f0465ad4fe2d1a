// Tests of panda_bullet_sim/motion_replay.h: a recording made with some parameters replays with a
// small deviation under those parameters and a larger one under others; malformed motion files
// are refused naming the line.
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "panda_bullet_sim/motion_replay.h"
#include "panda_bullet_sim/rope_world.h"

namespace panda_bullet_sim {
namespace {

/// Two sequences of `steps` random drags made with `params` (as generate_dataset makes them).
std::vector<MotionSequence> record(const RopeParams& params, int steps) {
  std::vector<MotionSequence> sequences;
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> node(0, 64);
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
      try {
        world.applyAction(i, delta);
      } catch (const std::invalid_argument&) {
        continue;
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
}

TEST(MotionReplay, ABadHorizonIsRefused) {
  EXPECT_THROW(replayMotion({}, RopeParams(), 0), std::invalid_argument);
}

}  // namespace
}  // namespace panda_bullet_sim
