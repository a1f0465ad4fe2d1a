// Tests of rope_common/topdown_camera.h at known points.
#include <stdexcept>

#include <gtest/gtest.h>

#include "rope_common/topdown_camera.h"

namespace rope_common {
namespace {

TEST(TopDownCameraTest, KnownPoints) {
  const TopDownCamera camera(1.12, 224);  // 5 mm per pixel
  EXPECT_DOUBLE_EQ(camera.metresPerPixel(), 0.005);
  // The table origin is the image centre: between pixels 111 and 112.
  EXPECT_TRUE(camera.tableToPixel({0.0, 0.0}).isApprox(Eigen::Vector2d(111.5, 111.5)));
  // Far edge (x = +0.56) is the top edge v = -0.5; the robot's left (y = +0.56) the left edge.
  EXPECT_TRUE(camera.tableToPixel({0.56, 0.56}).isApprox(Eigen::Vector2d(-0.5, -0.5)));
  EXPECT_TRUE(camera.tableToPixel({-0.56, -0.56}).isApprox(Eigen::Vector2d(223.5, 223.5)));
  // One pixel right is 5 mm toward the robot's right (-y).
  const Eigen::Vector2d p = camera.pixelToTable({112.5, 111.5});
  EXPECT_NEAR(p.x(), 0.0, 1e-12);
  EXPECT_NEAR(p.y(), -0.005, 1e-12);
  EXPECT_TRUE(camera.tableToNormalized({0.28, -0.56}).isApprox(Eigen::Vector2d(1.0, -0.5)));
}

TEST(TopDownCameraTest, ConversionsInvert) {
  const TopDownCamera camera(0.9, 224);
  for (double x : {-0.4, -0.1, 0.0, 0.33}) {
    for (double y : {-0.45, 0.2, 0.41}) {
      const Eigen::Vector2d xy(x, y);
      EXPECT_TRUE(camera.pixelToTable(camera.tableToPixel(xy)).isApprox(xy, 1e-12));
      EXPECT_TRUE(camera.normalizedToTable(camera.tableToNormalized(xy)).isApprox(xy, 1e-12));
    }
  }
}

TEST(TopDownCameraTest, WorkspaceAndBadParameters) {
  const TopDownCamera camera(1.0);
  EXPECT_TRUE(camera.inWorkspace({0.5, -0.5}));
  EXPECT_FALSE(camera.inWorkspace({0.51, 0.0}));
  EXPECT_THROW(TopDownCamera(0.0), std::invalid_argument);
  EXPECT_THROW(TopDownCamera(1.0, 0), std::invalid_argument);
}

}  // namespace
}  // namespace rope_common
