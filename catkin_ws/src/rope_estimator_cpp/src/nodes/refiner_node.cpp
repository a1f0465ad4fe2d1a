// refiner_node: refines rope states against the top-down image with the self-supervised loss.
// Subscribes camera/image_topdown and rope/state_coarse; for each image, starts from the coarse
// estimate of that frame (stamps within ~match_tolerance_s) or, without one, from its own last
// refined state (warm start), and publishes rope/state with per-point confidence and markers.
// With ~keep_better, a fresh coarse estimate no longer simply replaces the refined state: both are
// refined and the one the image explains best (RopeRefiner::refineCandidates) goes on.
// With ~track_predicted, the planner's rope/state_predicted (the state its dynamics model expects
// after the action it has just executed) starts the first frame stamped from its stamp to
// ~predicted_hold_s after it, and the frames after that in the window warm-start from the
// refined state: the coarse estimate is not used there (with ~keep_better it competes).
// Thin adapter over RopeRefiner; malformed input is logged with the reason and dropped.
#include <mutex>
#include <optional>
#include <string>

#include <cv_bridge/cv_bridge.h>
#include <ros/ros.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/image_encodings.h>
#include <visualization_msgs/MarkerArray.h>

#include "rope_common/node_params.h"
#include "rope_common/rope_markers.h"
#include "rope_common/rope_msgs_conversions.h"
#include "rope_common/topdown_camera.h"
#include "rope_estimator_cpp/rope_refiner.h"

namespace rope_estimator_cpp {
namespace {

class RefinerNode {
 public:
  RefinerNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) {
    using rope_common::atLeast;
    using rope_common::loggedParam;
    const double workspace_m = loggedParam(nh, "/workspace_m", 1.0, rope_common::above(0.0));
    camera_ = std::make_unique<rope_common::TopDownCamera>(workspace_m, 224);
    RopeRefinerOptions options;
    const std::string loss =
        loggedParam<std::string>(pnh, "loss", "gmm", rope_common::oneOf({"gmm", "l2"}));
    options.loss.kind = loss == "gmm" ? LossKind::kGmm : LossKind::kL2;
    options.loss.sigma_px =
        loggedParam(pnh, "sigma_px", options.loss.sigma_px, rope_common::above(0.0));
    options.max_iterations = loggedParam(pnh, "iterations", options.max_iterations, atLeast(1));
    options.rigid_iterations =
        loggedParam(pnh, "rigid_iterations", options.rigid_iterations, atLeast(0));
    options.model_refresh = loggedParam(pnh, "model_refresh", options.model_refresh, atLeast(1));
    options.slide_px = loggedParam(pnh, "slide_px", options.slide_px, atLeast(0.0));
    options.loss.clip_occlusion = loggedParam(pnh, "clip_occlusion", options.loss.clip_occlusion);
    // 0 m: the rope's length is unknown, the image decides.
    const double rope_length_m = loggedParam(pnh, "rope_length_m", 0.0, atLeast(0.0));
    options.regularizer.rope_length_weight = loggedParam(
        pnh, "rope_length_weight", options.regularizer.rope_length_weight, atLeast(0.0));
    options.regularizer.rope_length_px = rope_length_m * camera_->sizePx() / workspace_m;
    match_tolerance_s_ = loggedParam(pnh, "match_tolerance_s", 1.0, atLeast(0.0));
    keep_better_ = loggedParam(pnh, "keep_better", false);
    track_predicted_ = loggedParam(pnh, "track_predicted", false);
    predicted_hold_s_ = loggedParam(pnh, "predicted_hold_s", 3.0, rope_common::above(0.0));
    // Frames coming for this long (wall) without a coarse state: the refined state alone is not
    // published on (perception has stopped; the estimate would drift from the rope unseen).
    stale_after_s_ = loggedParam(pnh, "stale_after_s", 1.0, rope_common::above(0.0));
    rope_common::rejectUnknownParams(pnh);
    refiner_ = std::make_unique<RopeRefiner>(options);
    state_pub_ = nh.advertise<rope_msgs::RopeState>("rope/state", 5);
    markers_pub_ = nh.advertise<visualization_msgs::MarkerArray>("rope/markers", 2);
    coarse_sub_ = nh.subscribe("rope/state_coarse", 5, &RefinerNode::onCoarse, this);
    if (track_predicted_)
      predicted_sub_ = nh.subscribe("rope/state_predicted", 5, &RefinerNode::onPredicted, this);
    image_sub_ = nh.subscribe("camera/image_topdown", 2, &RefinerNode::onImage, this);
  }

 private:
  void onCoarse(const rope_msgs::RopeState& msg) {
    try {
      const rope_common::RopePoints points =
          rope_common::ropeStateToEigen(msg, "rope/state_coarse");
      std::lock_guard<std::mutex> lock(mutex_);
      coarse_ = points;
      coarse_stamp_ = msg.header.stamp;
      first_frame_without_coarse_.reset();
    } catch (const rope_common::MessageError& error) {
      ROS_ERROR("dropped a coarse state: %s", error.what());
    }
  }

  void onPredicted(const rope_msgs::RopeState& msg) {
    try {
      const rope_common::RopePoints points =
          rope_common::ropeStateToEigen(msg, "rope/state_predicted");
      std::lock_guard<std::mutex> lock(mutex_);
      predicted_ = points;
      predicted_stamp_ = msg.header.stamp;
      predicted_used_ = false;
    } catch (const rope_common::MessageError& error) {
      ROS_ERROR("dropped a predicted state: %s", error.what());
    }
  }

  /// Whether a frame stamped `stamp` lies in the window of the last prediction (caller locks).
  bool inPredictedWindow(const ros::Time& stamp) const {
    if (!predicted_) return false;
    const double after = (stamp - predicted_stamp_).toSec();
    return after >= -kPredictedLeadS && after <= predicted_hold_s_;
  }

  void onImage(const sensor_msgs::ImageConstPtr& msg) {
    if (msg->width != static_cast<unsigned>(camera_->sizePx()) ||
        msg->height != static_cast<unsigned>(camera_->sizePx())) {
      ROS_ERROR("camera/image_topdown is %u x %u, expected %d x %d: image dropped", msg->width,
                msg->height, camera_->sizePx(), camera_->sizePx());
      return;
    }
    cv_bridge::CvImageConstPtr rgb;
    try {
      rgb = cv_bridge::toCvShare(msg, sensor_msgs::image_encodings::RGB8);
    } catch (const cv_bridge::Exception& error) {
      ROS_ERROR("camera/image_topdown encoding is '%s' (%s): image dropped", msg->encoding.c_str(),
                error.what());
      return;
    }
    std::optional<rope_common::RopePoints> start, warm;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      // A gap in the frames far longer than usual is the camera's silence (a paused simulator),
      // not perception's: see the staleness below.
      const ros::WallTime now = ros::WallTime::now();
      const double gap_s = last_frame_wall_.isZero() ? 0.0 : (now - last_frame_wall_).toSec();
      last_frame_wall_ = now;
      const bool camera_was_silent = gap_s > stale_after_s_ && gap_s > 3.0 * typical_gap_s_;
      if (!camera_was_silent && gap_s > 0.0)
        typical_gap_s_ = typical_gap_s_ > 0.0 ? 0.9 * typical_gap_s_ + 0.1 * gap_s : gap_s;
      // Perception is slower than the camera: its estimate of frame k usually arrives after this
      // node has had frame k, so a fresh coarse state starts a later frame (the rope moves little
      // in that time, and the image loss corrects the rest) instead of waiting to be matched.
      const bool fresh =
          coarse_ && std::abs((coarse_stamp_ - msg->header.stamp).toSec()) <= match_tolerance_s_;
      if (track_predicted_ && inPredictedWindow(msg->header.stamp) && (last_ || !predicted_used_)) {
        // Tracking: the prediction (once), then the refined state; a fresh coarse state only
        // competes with keep_better.
        const rope_common::RopePoints tracked = predicted_used_ ? *last_ : *predicted_;
        predicted_used_ = true;
        ++tracked_frames_;
        if (keep_better_ && fresh) {
          start = coarse_;
          warm = tracked;
        } else {
          start = tracked;
        }
        if (fresh) coarse_.reset();
        ROS_INFO_THROTTLE(30.0,
                          "%d frames started from the planner's prediction or tracked from it",
                          tracked_frames_);
      } else if (fresh) {
        start = coarse_;
        coarse_.reset();  // used once; later frames warm-start from the refined state
        if (keep_better_ && last_) warm = last_;  // refined too; the better of the two goes on
      } else if (last_) {
        // Counted from the first frame after the last coarse state, and again after the camera
        // was silent, so that time it sent nothing (a paused simulator) does not count against
        // perception.
        if (!first_frame_without_coarse_ || camera_was_silent) first_frame_without_coarse_ = now;
        const double silent_s = (ros::WallTime::now() - *first_frame_without_coarse_).toSec();
        if (silent_s > stale_after_s_) {
          ROS_WARN_THROTTLE(5.0,
                            "stale: frames for %.1f s of wall time without a rope/state_coarse "
                            "(~stale_after_s %g): not publishing from the refined state alone",
                            silent_s, stale_after_s_);
          return;
        }
        start = last_;
      } else if (coarse_) {
        start = coarse_;  // no refined state yet: take the coarse one whatever its stamp
        coarse_.reset();
      }
    }
    if (!start) {
      ROS_WARN_THROTTLE(5.0, "no rope/state_coarse yet: nothing to refine");
      return;
    }
    auto toPixels = [this](const rope_common::RopePoints& points) {
      PixelPoints pixels(rope_common::kNumRopePoints, 2);
      for (int i = 0; i < rope_common::kNumRopePoints; ++i)
        pixels.row(i) = camera_->tableToPixel(points.row(i).transpose()).transpose();
      return pixels;
    };
    try {
      RopeRefinerResult result;
      if (warm) {
        CandidateRefinement choice =
            refiner_->refineCandidates(rgb->image, {toPixels(*start), toPixels(*warm)});
        ++(choice.best == 0 ? coarse_kept_ : warm_kept_);
        ROS_INFO_THROTTLE(
            30.0,
            "fresh coarse estimate against the refined state: coarse kept %d times, refined %d",
            coarse_kept_, warm_kept_);
        result = std::move(choice.results[choice.best]);
      } else {
        result = refiner_->refine(rgb->image, toPixels(*start));
      }
      rope_common::RopePoints refined;
      for (int i = 0; i < rope_common::kNumRopePoints; ++i)
        refined.row(i) = camera_->pixelToTable(result.points.row(i).transpose()).transpose();
      const rope_msgs::RopeState out = rope_common::eigenToRopeState(
          refined, msg->header.stamp, result.confidence.cwiseMax(0.0).cwiseMin(1.0));
      {
        std::lock_guard<std::mutex> lock(mutex_);
        last_ = refined;
      }
      state_pub_.publish(out);
      if (markers_pub_.getNumSubscribers() > 0)
        markers_pub_.publish(rope_common::ropeStateMarkers(out, "refined", 0.0F, 0.0F, 1.0F, 0.01));
    } catch (const std::exception& error) {
      ROS_ERROR("refinement failed: %s: frame dropped", error.what());
    }
  }

  std::unique_ptr<rope_common::TopDownCamera> camera_;
  std::unique_ptr<RopeRefiner> refiner_;
  double match_tolerance_s_ = 1.0;
  bool keep_better_ = false;
  bool track_predicted_ = false;
  double predicted_hold_s_ = 3.0;
  double stale_after_s_ = 1.0;
  /// When the first frame came that found no coarse state since the last one (reset by each).
  std::optional<ros::WallTime> first_frame_without_coarse_;
  ros::WallTime last_frame_wall_;  ///< when the last frame came
  double typical_gap_s_ = 0.0;     ///< the usual wall time between frames (a moving average)
  /// A frame stamped this long before the prediction still counts (the action's last sample).
  static constexpr double kPredictedLeadS = 0.05;
  int coarse_kept_ = 0, warm_kept_ = 0, tracked_frames_ = 0;
  bool predicted_used_ = false;
  std::optional<rope_common::RopePoints> predicted_;
  ros::Time predicted_stamp_;
  std::mutex mutex_;
  std::optional<rope_common::RopePoints> coarse_, last_;
  ros::Time coarse_stamp_;
  ros::Publisher state_pub_, markers_pub_;
  ros::Subscriber coarse_sub_, predicted_sub_, image_sub_;
};

}  // namespace
}  // namespace rope_estimator_cpp

int main(int argc, char** argv) {
  ros::init(argc, argv, "refiner_node");
  ros::NodeHandle nh, pnh("~");
  try {
    rope_estimator_cpp::RefinerNode node(nh, pnh);
    ros::spin();
  } catch (const std::exception& error) {
    ROS_FATAL("refiner_node: %s", error.what());
    return 1;
  }
  return 0;
}
