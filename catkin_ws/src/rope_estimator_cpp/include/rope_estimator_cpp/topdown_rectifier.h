// Rectification of a camera image to the ideal top-down view (rope_common::TopDownCamera) of the
// table plane z = 0, from the camera's intrinsics and distortion (as in CameraInfo: K and plumb_bob
// D) and its pose in the `table` frame. ROS-free; rectify_node feeds it CameraInfo and tf.
#pragma once

#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "rope_common/topdown_camera.h"

namespace rope_estimator_cpp {

struct CameraModel {
  int width = 0, height = 0;                        ///< pixels
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();  ///< intrinsics
  std::vector<double> distortion;  ///< plumb_bob k1 k2 p1 p2 k3 (empty or zeros: none)
  Eigen::Isometry3d pose_in_table = Eigen::Isometry3d::Identity();  ///< optical frame in `table`
};

class TopDownRectifier {
 public:
  /// Builds the per-pixel map once. Throws std::invalid_argument for a camera that does not see
  /// the table (a top-down pixel behind the camera) or bad intrinsics.
  TopDownRectifier(const rope_common::TopDownCamera& topdown, const CameraModel& camera);

  /// The top-down RGB image (size_px square; pixels the camera does not see are black). Throws
  /// std::invalid_argument naming both sizes when the image is not the camera's size.
  cv::Mat rectify(const cv::Mat& image) const;

  /// Where a table point (metres) appears in the camera image (pixels), with distortion.
  Eigen::Vector2d projectTablePoint(const Eigen::Vector2d& xy_m) const;

 private:
  rope_common::TopDownCamera topdown_;
  CameraModel camera_;
  cv::Mat map_x_, map_y_;
};

}  // namespace rope_estimator_cpp
