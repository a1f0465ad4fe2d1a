// Tests of panda_bullet_sim/dataset_generator.h: the layout, bit-identical files whatever the
// order (and so the number of processes) the shards are made in, resume, bad settings.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include <H5Cpp.h>
#include <gtest/gtest.h>

#include "panda_bullet_sim/dataset_generator.h"

namespace panda_bullet_sim {
namespace {

namespace fs = std::filesystem;

std::string bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

class DatasetGeneratorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/dataset_test_XXXXXX";
    root_ = mkdtemp(pattern);
  }
  void TearDown() override { fs::remove_all(root_); }
  DatasetConfig config(const std::string& dir) {
    fs::create_directories(root_ / dir);
    DatasetConfig c;
    c.count = 7;
    c.shard_size = 3;
    c.seed = 11;
    c.out = (root_ / dir / "set.h5").string();
    return c;
  }
  fs::path root_;
};

TEST_F(DatasetGeneratorTest, SameSeedSameBytesWhateverTheShardOrder) {
  DatasetConfig a = config("a"), b = config("b");
  a.domain = b.domain = Domain::kReal;
  for (long s : {0, 1, 2}) generateShard(a, s, nullptr);
  for (long s : {2, 0, 1}) generateShard(b, s, nullptr);  // as a second process would
  writeVirtualIndex(a);
  writeVirtualIndex(b);
  for (long s = 0; s < 3; ++s)
    EXPECT_EQ(bytes(a.shardPath(s)), bytes(b.shardPath(s))) << "shard " << s;
  EXPECT_EQ(bytes(a.out), bytes(b.out));
  DatasetConfig c = config("c");
  c.seed = 12;
  c.domain = Domain::kReal;
  generateShard(c, 0, nullptr);
  EXPECT_NE(bytes(a.shardPath(0)), bytes(c.shardPath(0)));
}

TEST_F(DatasetGeneratorTest, PerceptionLayoutThroughTheIndex) {
  DatasetConfig c = config("p");
  for (long s = 0; s < c.numShards(); ++s) generateShard(c, s, nullptr);
  writeVirtualIndex(c);
  H5::H5File file(c.out, H5F_ACC_RDONLY);
  H5::DataSet images = file.openDataSet("images");
  hsize_t dims[4];
  images.getSpace().getSimpleExtentDims(dims);
  EXPECT_EQ(dims[0], 7u);
  EXPECT_EQ(dims[1], 224u);
  EXPECT_EQ(dims[3], 3u);
  EXPECT_EQ(images.getDataType(), H5::PredType::NATIVE_UINT8);
  hsize_t state_dims[3];
  file.openDataSet("states").getSpace().getSimpleExtentDims(state_dims);
  EXPECT_EQ(state_dims[1], 65u);
  EXPECT_EQ(state_dims[2], 2u);
  std::vector<float> lengths(7);
  file.openDataSet("rope_length_m").read(lengths.data(), H5::PredType::NATIVE_FLOAT);
  for (float l : lengths) {
    EXPECT_GE(l, 0.63F);
    EXPECT_LE(l, 1.25F);
  }
  long long seed = 0;
  file.openAttribute("seed").read(H5::PredType::NATIVE_LLONG, &seed);
  EXPECT_EQ(seed, 11);
}

TEST_F(DatasetGeneratorTest, DynamicsSequencesRecordActionsThatMoveTheirNode) {
  DatasetConfig c = config("d");
  c.kind = DatasetKind::kDynamics;
  c.count = 2;
  c.shard_size = 2;
  c.steps = 4;
  c.images = false;
  c.length_min_m = c.length_max_m = 1.0;
  ASSERT_TRUE(generateShard(c, 0, nullptr));
  H5::H5File file(c.out, H5F_ACC_RDONLY);
  std::vector<float> states(2 * 5 * 65 * 2), deltas(2 * 4 * 2);
  std::vector<std::int16_t> nodes(2 * 4);
  file.openDataSet("states").read(states.data(), H5::PredType::NATIVE_FLOAT);
  file.openDataSet("action_delta").read(deltas.data(), H5::PredType::NATIVE_FLOAT);
  file.openDataSet("action_node").read(nodes.data(), H5::PredType::NATIVE_INT16);
  EXPECT_FALSE(H5Lexists(file.getId(), "images", H5P_DEFAULT) > 0);
  for (int k = 0; k < 2; ++k) {
    for (int t = 0; t < 4; ++t) {
      const int node = nodes[k * 4 + t];
      ASSERT_GE(node, 0);
      ASSERT_LE(node, 64);
      const double dx = deltas[(k * 4 + t) * 2], dy = deltas[(k * 4 + t) * 2 + 1];
      EXPECT_GE(std::hypot(dx, dy), 0.01 - 1e-6);
      EXPECT_LE(std::hypot(dx, dy), 0.03 + 1e-6);
      auto at = [&](int step, int axis) { return states[((k * 5 + step) * 65 + node) * 2 + axis]; };
      const double mx = at(t + 1, 0) - at(t, 0), my = at(t + 1, 1) - at(t, 1);
      EXPECT_LT(std::hypot(mx - dx, my - dy), 0.006) << "sequence " << k << " step " << t;
    }
  }
}

TEST_F(DatasetGeneratorTest, ResumeKeepsFinishedShardsAndIgnoresPartialOnes) {
  DatasetConfig c = config("r");
  ASSERT_TRUE(generateShard(c, 0, nullptr));
  const std::string first = bytes(c.shardPath(0));
  std::ofstream(c.shardPath(1) + ".partial") << "interrupted";
  std::atomic<long> progress{0};
  EXPECT_FALSE(generateShard(c, 0, &progress));  // already there
  EXPECT_EQ(progress.load(), 3);
  EXPECT_TRUE(generateShard(c, 1, &progress));  // the partial file does not count
  EXPECT_EQ(progress.load(), 6);
  EXPECT_EQ(bytes(c.shardPath(0)), first);
  EXPECT_FALSE(fs::exists(c.shardPath(1) + ".partial"));
}

TEST_F(DatasetGeneratorTest, ResumeRefusesShardsMadeWithOtherSettings) {
  DatasetConfig c = config("o");
  ASSERT_TRUE(generateShard(c, 0, nullptr));
  const std::string first = bytes(c.shardPath(0));
  auto refusal = [&](const DatasetConfig& other) -> std::string {
    try {
      generateShard(other, 0, nullptr);
    } catch (const std::runtime_error& error) {
      return error.what();
    }
    return "(extended)";
  };
  DatasetConfig seed = c;
  seed.seed = 12;
  EXPECT_NE(refusal(seed).find("its seed is 11, this run's 12"), std::string::npos)
      << refusal(seed);
  DatasetConfig domain = c;
  domain.domain = Domain::kReal;
  EXPECT_NE(refusal(domain).find("its domain is 'plain', this run's 'real'"), std::string::npos)
      << refusal(domain);
  DatasetConfig rope = c;
  rope.rope.bending_stiffness_nm2 = 1e-3;
  const std::string why = refusal(rope);
  EXPECT_NE(why.find("rope_params_yaml is 'bending_stiffness_nm2: 0.0005"), std::string::npos)
      << why;
  EXPECT_NE(why.find("this run's 'bending_stiffness_nm2: 0.001"), std::string::npos) << why;
  DatasetConfig more = c;
  more.count = 9;  // the same shard file, another dataset's layout
  EXPECT_NE(refusal(more).find("its total_count is 7, this run's 9"), std::string::npos)
      << refusal(more);
  EXPECT_EQ(bytes(c.shardPath(0)), first);  // nothing was overwritten
  EXPECT_FALSE(generateShard(c, 0, nullptr));
}

TEST_F(DatasetGeneratorTest, RealWithoutHidesFactorsAndKeepsTheStatesAndTheRest) {
  auto make = [&](const std::string& dir, const std::string& without) {
    DatasetConfig c = config(dir);
    c.kind = DatasetKind::kDynamics;
    c.domain = Domain::kReal;
    c.count = c.shard_size = 3;
    c.steps = 3;
    c.length_min_m = c.length_max_m = 1.0;
    c.real_without = without;
    EXPECT_TRUE(generateShard(c, 0, nullptr));
    H5::H5File file(c.out, H5F_ACC_RDONLY);
    std::vector<float> states(3 * 4 * 65 * 2);
    std::vector<std::uint8_t> images(3 * 4 * 224 * 224 * 3);
    file.openDataSet("states").read(states.data(), H5::PredType::NATIVE_FLOAT);
    file.openDataSet("images").read(images.data(), H5::PredType::NATIVE_UINT8);
    return std::make_pair(states, images);
  };
  const auto full = make("full", "");
  const auto no_noise = make("no_noise", "noise");
  const auto bare = make("bare", "arm,distractors,texture,colours,light,shadow,noise");
  EXPECT_EQ(full.first, no_noise.first);  // the noise draws still happen
  EXPECT_EQ(full.first, bare.first);
  EXPECT_NE(full.second, no_noise.second);
  // With every factor hidden, only the plain look's colours (and their antialiased and shaded
  // mixtures, red to white) are left: green and blue stay equal.
  long off_plain = 0;
  for (std::size_t i = 0; i < bare.second.size(); i += 3)
    off_plain += bare.second[i + 1] != bare.second[i + 2];
  EXPECT_EQ(off_plain, 0);
}

TEST_F(DatasetGeneratorTest, BadSettingsAreRejected) {
  DatasetConfig c = config("x");
  c.count = 0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = config("x");
  c.out = "set.hdf";
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = config("x");
  c.displacement_max_m = 0.5;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  EXPECT_THROW(parseDatasetKind("images"), std::invalid_argument);
  c = config("x");
  c.real_without = "arm";  // the plain domain has no arm to hide
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c.domain = Domain::kReal;
  EXPECT_NO_THROW(c.validate());
  c.real_without = "arm,glare";
  try {
    c.validate();
    ADD_FAILURE() << "an unknown factor was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("'glare'"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace panda_bullet_sim
