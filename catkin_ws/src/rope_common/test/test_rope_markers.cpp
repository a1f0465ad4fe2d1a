// Tests of rope_common/rope_markers.h.
#include <gtest/gtest.h>

#include "rope_common/rope_markers.h"
#include "rope_common/rope_msgs_conversions.h"

namespace rope_common {
namespace {

TEST(RopeMarkersTest, ALineStripThroughThePointsInTheStatesFrame) {
  RopePoints points;
  for (int i = 0; i < kNumRopePoints; ++i) points.row(i) << i / 64.0, 0.2;
  const auto msg = eigenToRopeState(points, ros::Time(3));
  const auto markers = ropeStateMarkers(msg, "refined", 0.0F, 0.0F, 1.0F, 0.012);
  ASSERT_EQ(markers.markers.size(), 1u);
  const auto& line = markers.markers[0];
  EXPECT_EQ(line.type, visualization_msgs::Marker::LINE_STRIP);
  EXPECT_EQ(line.ns, "refined");
  EXPECT_EQ(line.header.frame_id, "table");
  EXPECT_EQ(line.header.stamp, ros::Time(3));
  ASSERT_EQ(line.points.size(), 65u);
  EXPECT_DOUBLE_EQ(line.points[64].x, 1.0);
  EXPECT_DOUBLE_EQ(line.scale.x, 0.012);
  EXPECT_FLOAT_EQ(line.color.b, 1.0F);
  EXPECT_FLOAT_EQ(line.color.a, 1.0F);
  EXPECT_DOUBLE_EQ(line.pose.orientation.w, 1.0);
}

}  // namespace
}  // namespace rope_common
