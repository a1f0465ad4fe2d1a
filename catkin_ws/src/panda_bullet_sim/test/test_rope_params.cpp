// Tests of panda_bullet_sim/rope_params.h: YAML, overrides and the error messages.
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "panda_bullet_sim/rope_params.h"

namespace panda_bullet_sim {
namespace {

std::string writeTemp(const std::string& text) {
  char name[] = "/tmp/rope_params_XXXXXX";
  const int fd = mkstemp(name);
  std::ofstream(name) << text;
  close(fd);
  return name;
}

template <typename Call>
void expectInvalid(Call call, const std::string& needle) {
  try {
    call();
    ADD_FAILURE() << "no exception, expected one mentioning '" << needle << "'";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find(needle), std::string::npos) << error.what();
  }
}

TEST(RopeParamsTest, DefaultsAreValid) { EXPECT_NO_THROW(RopeParams().validate()); }

TEST(RopeParamsTest, YamlThenOverrides) {
  const std::string file = writeTemp("length_m: 0.8\nnum_nodes: 129\nfriction_coefficient: 0.5\n");
  const RopeParams p = loadRopeParams(file, {"friction_coefficient=0.7"});
  EXPECT_DOUBLE_EQ(p.length_m, 0.8);
  EXPECT_EQ(p.num_nodes, 129);
  EXPECT_DOUBLE_EQ(p.friction_coefficient, 0.7);
  EXPECT_DOUBLE_EQ(p.radius_m, RopeParams().radius_m);
  std::remove(file.c_str());
}

TEST(RopeParamsTest, ToYamlRoundTrips) {
  RopeParams p;
  p.set("bending_stiffness_nm2", "0.0025");
  p.set("substeps", "3");
  const std::string file = writeTemp(p.toYaml());
  const RopeParams back = loadRopeParams(file);
  EXPECT_DOUBLE_EQ(back.bending_stiffness_nm2, 0.0025);
  EXPECT_EQ(back.substeps, 3);
  EXPECT_DOUBLE_EQ(back.time_step_s, p.time_step_s);
  std::remove(file.c_str());
}

TEST(RopeParamsTest, ErrorsNameTheKeyAndValue) {
  expectInvalid([] { loadRopeParams("", {"lenght_m=1"}); }, "unknown rope parameter 'lenght_m'");
  expectInvalid([] { loadRopeParams("", {"length_m=long"}); },
                "length_m is 'long', expected a number");
  expectInvalid([] { loadRopeParams("", {"num_nodes=70.5"}); }, "num_nodes is '70.5'");
  expectInvalid([] { loadRopeParams("", {"num_nodes=12"}); },
                "num_nodes is 12, expected 65 to 1025");
  expectInvalid([] { loadRopeParams("", {"friction_coefficient"}); }, "not of the form key=value");
  // The Bullet coefficients of old are gone: a file that still sets one says so.
  expectInvalid([] { loadRopeParams("", {"bending_stiffness=0.06"}); },
                "unknown rope parameter 'bending_stiffness'");
  expectInvalid([] { loadRopeParams("/no/such/file.yaml"); }, "cannot read rope parameters");
  const std::string file = writeTemp("damping_per_s: -3\n");
  expectInvalid([&] { loadRopeParams(file); }, "damping_per_s is -3, expected 0 to 1000");
  std::remove(file.c_str());
}

}  // namespace
}  // namespace panda_bullet_sim
