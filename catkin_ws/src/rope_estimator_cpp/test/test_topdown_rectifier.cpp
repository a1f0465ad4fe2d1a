// Tests of rope_estimator_cpp/topdown_rectifier.h: a dot on the table, seen by an oblique camera
// (with and without lens distortion), lands in the top-down image where TopDownCamera says.
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "rope_estimator_cpp/topdown_rectifier.h"

namespace rope_estimator_cpp {
namespace {

CameraModel kinectAbove(std::vector<double> distortion) {
  CameraModel c;
  c.width = 640;
  c.height = 480;
  c.k << 525, 0, 319.5, 0, 525, 239.5, 0, 0, 1;
  c.distortion = std::move(distortion);
  // 1 m above the table, 0.9 m beyond its centre, looking at the centre (as the simulator's).
  const Eigen::Vector3d eye(0.9, 0.0, 1.0);
  const Eigen::Vector3d z = (-eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  c.pose_in_table.linear().col(0) = x;
  c.pose_in_table.linear().col(1) = z.cross(x);
  c.pose_in_table.linear().col(2) = z;
  c.pose_in_table.translation() = eye;
  return c;
}

// The brightness-weighted centre of the top-down image.
Eigen::Vector2d centroid(const cv::Mat& rgb) {
  cv::Mat gray;
  cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
  const cv::Moments m = cv::moments(gray);
  return {m.m10 / m.m00, m.m01 / m.m00};
}

void expectDotLandsRight(const CameraModel& camera) {
  const rope_common::TopDownCamera topdown(1.0, 224);
  const TopDownRectifier rectifier(topdown, camera);
  for (const Eigen::Vector2d point :
       {Eigen::Vector2d(0.1, -0.2), Eigen::Vector2d(-0.3, 0.25), Eigen::Vector2d(0.35, 0.3)}) {
    // A disc of 1.5 cm radius on the table, drawn in the camera image through the projection of
    // its outline.
    std::vector<cv::Point> outline;
    for (int k = 0; k < 64; ++k) {
      const double a = 2 * M_PI * k / 64;
      const Eigen::Vector2d px =
          rectifier.projectTablePoint(point + 0.015 * Eigen::Vector2d(std::cos(a), std::sin(a)));
      outline.emplace_back(static_cast<int>(std::lround(px.x() * 16)),
                           static_cast<int>(std::lround(px.y() * 16)));
    }
    cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar::all(0));
    cv::fillPoly(image, std::vector<std::vector<cv::Point>>{outline}, cv::Scalar::all(255),
                 cv::LINE_AA, 4);
    const cv::Mat top = rectifier.rectify(image);
    ASSERT_EQ(top.rows, 224);
    ASSERT_EQ(top.cols, 224);
    const Eigen::Vector2d expected = topdown.tableToPixel(point);
    EXPECT_LT((centroid(top) - expected).norm(), 1.0) << "table point " << point.transpose();
  }
}

TEST(TopDownRectifierTest, AKnownTablePointLandsWithinAPixel) {
  expectDotLandsRight(kinectAbove({}));
}

TEST(TopDownRectifierTest, LensDistortionIsUndone) {
  expectDotLandsRight(kinectAbove({0.12, -0.25, 0.001, -0.0015, 0.08}));
}

TEST(TopDownRectifierTest, WrongImageSizeAndBadCamerasAreRejected) {
  const TopDownRectifier rectifier(rope_common::TopDownCamera(1.0), kinectAbove({}));
  try {
    rectifier.rectify(cv::Mat(240, 320, CV_8UC3));
    FAIL() << "no error";
  } catch (const std::invalid_argument& error) {
    EXPECT_STREQ(error.what(), "image is 320 x 240, camera info says 640 x 480");
  }
  CameraModel upward = kinectAbove({});
  upward.pose_in_table.translation().z() = 1.0;
  upward.pose_in_table.linear() = Eigen::Matrix3d::Identity();  // above the table, looking up
  EXPECT_THROW(TopDownRectifier(rope_common::TopDownCamera(1.0), upward), std::invalid_argument);
  CameraModel no_focal = kinectAbove({});
  no_focal.k(0, 0) = 0;
  EXPECT_THROW(TopDownRectifier(rope_common::TopDownCamera(1.0), no_focal), std::invalid_argument);
}

}  // namespace
}  // namespace rope_estimator_cpp
