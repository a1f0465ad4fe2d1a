// rectify_node: warps camera/image_raw to the 224 x 224 top-down camera/image_topdown of the table
// plane, from camera/camera_info and the camera's pose in `table` (tf). Thin adapter over
// TopDownRectifier; a malformed image is logged with the reason and dropped.
#include <memory>
#include <mutex>

#include <cv_bridge/cv_bridge.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include "rope_common/node_params.h"
#include "rope_estimator_cpp/topdown_rectifier.h"

namespace rope_estimator_cpp {
namespace {

Eigen::Isometry3d toEigen(const geometry_msgs::Transform& t) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() << t.translation.x, t.translation.y, t.translation.z;
  pose.linear() =
      Eigen::Quaterniond(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z).toRotationMatrix();
  return pose;
}

class RectifyNode {
 public:
  RectifyNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : listener_(tf_) {
    using rope_common::loggedParam;
    const double workspace_m = loggedParam(nh, "/workspace_m", 1.0, rope_common::above(0.0));
    const int size_px = loggedParam(pnh, "size_px", 224, rope_common::atLeast(8));
    table_frame_ = loggedParam<std::string>(pnh, "table_frame", "table");
    rope_common::rejectUnknownParams(pnh);
    topdown_ = std::make_unique<rope_common::TopDownCamera>(workspace_m, size_px);
    pub_ = nh.advertise<sensor_msgs::Image>("camera/image_topdown", 2);
    info_sub_ = nh.subscribe("camera/camera_info", 2, &RectifyNode::onInfo, this);
    image_sub_ = nh.subscribe("camera/image_raw", 2, &RectifyNode::onImage, this);
  }

 private:
  void onInfo(const sensor_msgs::CameraInfoConstPtr& info) {
    std::lock_guard<std::mutex> lock(mutex_);
    info_ = info;
  }

  void onImage(const sensor_msgs::ImageConstPtr& msg) {
    sensor_msgs::CameraInfoConstPtr info;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      info = info_;
    }
    if (!info) {
      ROS_WARN_THROTTLE(5.0, "no camera/camera_info yet: image dropped");
      return;
    }
    if (msg->width != info->width || msg->height != info->height) {
      ROS_ERROR("camera/image_raw is %u x %u, camera_info says %u x %u: image dropped", msg->width,
                msg->height, info->width, info->height);
      return;
    }
    cv_bridge::CvImageConstPtr rgb;
    try {
      rgb = cv_bridge::toCvShare(msg, sensor_msgs::image_encodings::RGB8);
    } catch (const cv_bridge::Exception& error) {
      ROS_ERROR("camera/image_raw encoding is '%s', not convertible to rgb8 (%s): image dropped",
                msg->encoding.c_str(), error.what());
      return;
    }
    geometry_msgs::TransformStamped pose;
    try {
      pose =
          tf_.lookupTransform(table_frame_, msg->header.frame_id, ros::Time(0), ros::Duration(0.2));
    } catch (const tf2::TransformException& error) {
      ROS_WARN_THROTTLE(5.0, "no pose of '%s' in '%s': %s", msg->header.frame_id.c_str(),
                        table_frame_.c_str(), error.what());
      return;
    }
    try {
      CameraModel camera;
      camera.width = static_cast<int>(info->width);
      camera.height = static_cast<int>(info->height);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) camera.k(r, c) = info->K[3 * r + c];
      camera.distortion.assign(info->D.begin(), info->D.end());
      camera.pose_in_table = toEigen(pose.transform);
      if (!rectifier_ || !sameCamera(camera)) {
        rectifier_ = std::make_unique<TopDownRectifier>(*topdown_, camera);
        camera_ = camera;
      }
      cv_bridge::CvImage out(msg->header, sensor_msgs::image_encodings::RGB8,
                             rectifier_->rectify(rgb->image));
      out.header.frame_id = table_frame_;
      pub_.publish(out.toImageMsg());
    } catch (const std::exception& error) {
      ROS_ERROR("cannot rectify: %s: image dropped", error.what());
    }
  }

  bool sameCamera(const CameraModel& c) const {
    return c.width == camera_.width && c.height == camera_.height && c.k == camera_.k &&
           c.distortion == camera_.distortion &&
           c.pose_in_table.isApprox(camera_.pose_in_table, 1e-9);
  }

  tf2_ros::Buffer tf_;
  tf2_ros::TransformListener listener_;
  std::string table_frame_;
  std::unique_ptr<rope_common::TopDownCamera> topdown_;
  std::unique_ptr<TopDownRectifier> rectifier_;
  CameraModel camera_;
  std::mutex mutex_;
  sensor_msgs::CameraInfoConstPtr info_;
  ros::Publisher pub_;
  ros::Subscriber info_sub_, image_sub_;
};

}  // namespace
}  // namespace rope_estimator_cpp

int main(int argc, char** argv) {
  ros::init(argc, argv, "rectify_node");
  ros::NodeHandle nh, pnh("~");
  try {
    rope_estimator_cpp::RectifyNode node(nh, pnh);
    ros::spin();
  } catch (const std::exception& error) {
    ROS_FATAL("rectify_node: %s", error.what());
    return 1;
  }
  return 0;
}
