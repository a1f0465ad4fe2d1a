// Tests of panda_bullet_sim/camera_renderer.h: where the rope lands in both cameras, the plain
// look, determinism of the real domain, and the arm hiding the rope.
#include <random>

#include <gtest/gtest.h>

#include "panda_bullet_sim/camera_renderer.h"
#include "panda_bullet_sim/sim_config.h"

namespace panda_bullet_sim {
namespace {

bool isRopeRed(const cv::Vec3b& rgb) { return rgb[0] > 150 && rgb[1] < 100 && rgb[2] < 100; }

class CameraRendererTest : public ::testing::Test {
 protected:
  CameraRendererTest() : renderer_(topdown_, 0.006, kinematics_) {
    rope_.resize(2, 2);
    rope_ << 0.2, -0.3, 0.2, 0.3;  // a straight rope across the far half of the table
  }
  rope_common::TopDownCamera topdown_{1.0, 224};
  PandaKinematics kinematics_{defaultBaseInTable()};
  CameraRenderer renderer_;
  rope_common::Polyline rope_;
  std::mt19937_64 rng_{0};
};

TEST_F(CameraRendererTest, PlainTopDownIsRedRopeOnWhiteWhereTheCameraModelSays) {
  const cv::Mat image =
      renderer_.renderTopDown(rope_, Appearance::plain(), PandaLimits::ready(), rng_);
  ASSERT_EQ(image.rows, 224);
  ASSERT_EQ(image.cols, 224);
  ASSERT_EQ(image.type(), CV_8UC3);
  const Eigen::Vector2d on = topdown_.tableToPixel({0.2, 0.0});
  const cv::Vec3b rope = image.at<cv::Vec3b>(static_cast<int>(std::lround(on.y())),
                                             static_cast<int>(std::lround(on.x())));
  EXPECT_GT(rope[0], 150);  // red
  EXPECT_LT(rope[1], 100);
  const Eigen::Vector2d off = topdown_.tableToPixel({-0.2, 0.0});
  EXPECT_EQ(image.at<cv::Vec3b>(static_cast<int>(off.y()), static_cast<int>(off.x())),
            cv::Vec3b(255, 255, 255));
  // The rope's width: about 2 r / (metres per pixel) = 2.7 pixels of reddish pixels across.
  int red = 0;
  for (int v = 0; v < 224; ++v) red += image.at<cv::Vec3b>(v, static_cast<int>(on.x()))[1] < 200;
  EXPECT_GE(red, 2);
  EXPECT_LE(red, 5);
}

TEST_F(CameraRendererTest, PerspectiveViewPutsTheRopeWhereTheProjectionSays) {
  const PerspectiveCamera camera = defaultPerspectiveCamera();
  const cv::Mat image =
      renderer_.renderPerspective(rope_, Appearance::plain(), PandaLimits::ready(), camera, rng_);
  ASSERT_EQ(image.cols, 640);
  ASSERT_EQ(image.rows, 480);
  Eigen::Vector2d pixel;
  ASSERT_TRUE(camera.project({0.2, 0.0, 0.0}, &pixel));
  const cv::Vec3b on = image.at<cv::Vec3b>(static_cast<int>(std::lround(pixel.y())),
                                           static_cast<int>(std::lround(pixel.x())));
  EXPECT_GT(on[0], 150);
  EXPECT_LT(on[1], 120);
  ASSERT_TRUE(camera.project({-0.1, 0.2, 0.0}, &pixel));
  EXPECT_EQ(image.at<cv::Vec3b>(static_cast<int>(pixel.y()), static_cast<int>(pixel.x())),
            cv::Vec3b(255, 255, 255));
  // The homography agrees with the projection.
  const Eigen::Vector3d h = camera.tableHomography() * Eigen::Vector3d(0.3, -0.2, 1.0);
  ASSERT_TRUE(camera.project({0.3, -0.2, 0.0}, &pixel));
  EXPECT_NEAR(h.x() / h.z(), pixel.x(), 1e-9);
  EXPECT_NEAR(h.y() / h.z(), pixel.y(), 1e-9);
}

TEST_F(CameraRendererTest, RealDomainIsSeededAndVaries) {
  std::mt19937_64 a(5), b(5), c(6);
  const Appearance la = Appearance::randomReal(a, 1.0), lb = Appearance::randomReal(b, 1.0),
                   lc = Appearance::randomReal(c, 1.0);
  std::mt19937_64 na(1), nb(1), nc(1);
  const cv::Mat ia = renderer_.renderTopDown(rope_, la, PandaLimits::ready(), na);
  const cv::Mat ib = renderer_.renderTopDown(rope_, lb, PandaLimits::ready(), nb);
  const cv::Mat ic = renderer_.renderTopDown(rope_, lc, PandaLimits::ready(), nc);
  EXPECT_EQ(cv::norm(ia, ib, cv::NORM_L1), 0.0);
  EXPECT_GT(cv::norm(ia, ic, cv::NORM_L1), 1000.0);
}

TEST_F(CameraRendererTest, TheArmHidesTheRopeUnderIt) {
  Appearance look = Appearance::plain();
  look.draw_arm = true;
  const JointVector q = kinematics_.inverseTopDownInTable({0.2, 0.0, 0.05}, 0.0);
  const cv::Mat image = renderer_.renderTopDown(rope_, look, q, rng_);
  const Eigen::Vector2d under = topdown_.tableToPixel({0.2, 0.0});
  const cv::Vec3b seen = image.at<cv::Vec3b>(static_cast<int>(std::lround(under.y())),
                                             static_cast<int>(std::lround(under.x())));
  EXPECT_FALSE(isRopeRed(seen)) << "the rope shows through the gripper: " << seen;
  // Away from the arm the rope is still red.
  const Eigen::Vector2d away = topdown_.tableToPixel({0.2, 0.25});
  EXPECT_TRUE(isRopeRed(image.at<cv::Vec3b>(static_cast<int>(std::lround(away.y())),
                                            static_cast<int>(std::lround(away.x())))));
}

TEST(DomainTest, ParsesAndRejects) {
  EXPECT_EQ(parseDomain("real"), Domain::kReal);
  EXPECT_EQ(domainName(parseDomain("plain")), "plain");
  EXPECT_THROW(parseDomain("photo"), std::invalid_argument);
}

}  // namespace
}  // namespace panda_bullet_sim
