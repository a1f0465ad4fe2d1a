#include "rope_estimator_cpp/topdown_rectifier.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace rope_estimator_cpp {
namespace {

cv::Mat toCv(const Eigen::Matrix3d& m) {
  cv::Mat out(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.at<double>(r, c) = m(r, c);
  return out;
}

}  // namespace

TopDownRectifier::TopDownRectifier(const rope_common::TopDownCamera& topdown,
                                   const CameraModel& camera)
    : topdown_(topdown), camera_(camera) {
  if (camera.width <= 0 || camera.height <= 0)
    throw std::invalid_argument("camera size is " + std::to_string(camera.width) + " x " +
                                std::to_string(camera.height));
  if (!(camera.k(0, 0) > 0) || !(camera.k(1, 1) > 0))
    throw std::invalid_argument("camera intrinsics K have fx = " + std::to_string(camera.k(0, 0)) +
                                ", fy = " + std::to_string(camera.k(1, 1)) + ", expected > 0");
  const int n = topdown.sizePx();
  std::vector<cv::Point3d> in_camera;
  in_camera.reserve(static_cast<std::size_t>(n) * n);
  const Eigen::Isometry3d table_to_camera = camera.pose_in_table.inverse();
  for (int v = 0; v < n; ++v) {
    for (int u = 0; u < n; ++u) {
      const Eigen::Vector2d xy = topdown.pixelToTable(Eigen::Vector2d(u, v));
      const Eigen::Vector3d p = table_to_camera * Eigen::Vector3d(xy.x(), xy.y(), 0.0);
      if (p.z() <= 1e-6)
        throw std::invalid_argument("the table point (" + std::to_string(xy.x()) + ", " +
                                    std::to_string(xy.y()) + ") m is behind the camera");
      in_camera.emplace_back(p.x(), p.y(), p.z());
    }
  }
  std::vector<cv::Point2d> pixels;
  cv::projectPoints(in_camera, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), toCv(camera.k),
                    cv::Mat(camera.distortion, true), pixels);
  map_x_.create(n, n, CV_32FC1);
  map_y_.create(n, n, CV_32FC1);
  for (int v = 0; v < n; ++v) {
    for (int u = 0; u < n; ++u) {
      const cv::Point2d& p = pixels[static_cast<std::size_t>(v) * n + u];
      map_x_.at<float>(v, u) = static_cast<float>(p.x);
      map_y_.at<float>(v, u) = static_cast<float>(p.y);
    }
  }
}

cv::Mat TopDownRectifier::rectify(const cv::Mat& image) const {
  if (image.cols != camera_.width || image.rows != camera_.height)
    throw std::invalid_argument("image is " + std::to_string(image.cols) + " x " +
                                std::to_string(image.rows) + ", camera info says " +
                                std::to_string(camera_.width) + " x " +
                                std::to_string(camera_.height));
  cv::Mat out;
  cv::remap(image, out, map_x_, map_y_, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return out;
}

Eigen::Vector2d TopDownRectifier::projectTablePoint(const Eigen::Vector2d& xy_m) const {
  const Eigen::Vector3d p =
      camera_.pose_in_table.inverse() * Eigen::Vector3d(xy_m.x(), xy_m.y(), 0.0);
  std::vector<cv::Point2d> pixels;
  cv::projectPoints(std::vector<cv::Point3d>{{p.x(), p.y(), p.z()}}, cv::Vec3d(0, 0, 0),
                    cv::Vec3d(0, 0, 0), toCv(camera_.k), cv::Mat(camera_.distortion, true), pixels);
  return {pixels[0].x, pixels[0].y};
}

}  // namespace rope_estimator_cpp
