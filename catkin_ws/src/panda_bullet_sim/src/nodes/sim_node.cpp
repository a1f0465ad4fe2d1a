// sim_node: the simulated Panda cell. Thin adapter over RopeWorld, PandaKinematics,
// CameraRenderer and JointTrajectory: reads parameters, converts messages, runs the physics.
#include <chrono>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

#include <actionlib/server/simple_action_server.h>
#include <ros/package.h>
#include <ros/ros.h>
#include <rosgraph_msgs/Clock.h>
#include <std_srvs/SetBool.h>
#include <tf2_ros/static_transform_broadcaster.h>
#include <tf2_ros/transform_broadcaster.h>
#include <visualization_msgs/MarkerArray.h>

#include "panda_bullet_sim/camera_renderer.h"
#include "panda_bullet_sim/rope_world.h"
#include "panda_bullet_sim/sim_config.h"
#include "panda_model/joint_trajectory.h"
#include "rope_common/node_params.h"
#include "rope_common/rope_markers.h"
#include "rope_common/rope_msgs_conversions.h"
#include "rope_msgs/FollowTrajectoryAction.h"
#include "rope_msgs/Grasp.h"
#include "rope_msgs/Release.h"
#include "rope_msgs/ResetRope.h"
#include "sim_messages.h"

namespace panda_bullet_sim {
namespace {

using panda_model::JointTrajectory;
using panda_model::TrajectoryCheck;

using rope_common::above;
using rope_common::atLeast;
using rope_common::loggedParam;

class SimNode {
 public:
  SimNode(ros::NodeHandle& nh, ros::NodeHandle& pnh)
      : nh_(nh), action_server_(nh, "panda/follow_trajectory", false) {
    std::string params_file = loggedParam<std::string>(
        pnh, "rope_params", ros::package::getPath("panda_bullet_sim") + "/config/rope.yaml");
    const auto overrides =
        loggedParam<std::vector<std::string>>(pnh, "rope_overrides", std::vector<std::string>{});
    RopeParams rope = loadRopeParams(params_file, overrides);
    rope.workspace_m = loggedParam(nh, "/workspace_m", rope.workspace_m, above(0.0));
    rope.validate();
    ROS_INFO_STREAM("rope parameters:\n" << rope.toYaml());
    seed_ = static_cast<unsigned>(loggedParam(pnh, "seed", 0, atLeast(0)));
    rate_hz_ = loggedParam(pnh, "publish_rate_hz", 10.0, above(0.0));
    real_time_factor_ = loggedParam(pnh, "real_time_factor", 1.0, atLeast(0.0));
    clock_rate_hz_ = loggedParam(pnh, "clock_rate_hz", 100.0, above(0.0));
    capture_radius_m_ = loggedParam(pnh, "grasp_capture_radius_m", 0.02, above(0.0));
    publish_topdown_ = loggedParam(pnh, "publish_topdown", false);
    stretch_reset_s_ = loggedParam(pnh, "stretch_reset_s", 5.0, above(0.0));
    pause_timeout_s_ = loggedParam(pnh, "pause_timeout_s", 60.0, above(0.0));
    use_sim_time_ = loggedParam(nh, "/use_sim_time", false);

    Eigen::Isometry3d base = defaultBaseInTable();
    base.translation() = vectorParam(pnh, "base_position_m", base.translation());
    const double base_yaw = loggedParam(pnh, "base_yaw_rad", 0.0);
    base.linear() = Eigen::AngleAxisd(base_yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    PerspectiveCamera defaults = defaultPerspectiveCamera();
    camera_ = PerspectiveCamera::lookingAt(
        vectorParam(pnh, "camera_eye_m", defaults.pose_in_table.translation()),
        vectorParam(pnh, "camera_target_m", Eigen::Vector3d::Zero()));
    const std::string domain =
        loggedParam<std::string>(pnh, "domain", "plain", rope_common::oneOf({"plain", "real"}));
    rope_common::rejectUnknownParams(pnh);

    world_ = std::make_unique<RopeWorld>(rope);
    kinematics_ = PandaKinematics(base);
    renderer_ = std::make_unique<CameraRenderer>(rope_common::TopDownCamera(rope.workspace_m),
                                                 rope.radius_m, kinematics_);
    std::mt19937_64 look_rng(seed_);
    appearance_ = parseDomain(domain) == Domain::kReal
                      ? Appearance::randomReal(look_rng, rope.workspace_m)
                      : Appearance::plain();
    appearance_.draw_arm = true;
    q_ = PandaLimits::ready();
    world_->setGripperPosition(kinematics_.tcpPoseInTable(q_).translation());
    std::mt19937_64 rope_rng(seed_);
    world_->resetRandom(rope_rng);

    image_pub_ = nh.advertise<sensor_msgs::Image>("camera/image_raw", 2);
    info_pub_ = nh.advertise<sensor_msgs::CameraInfo>("camera/camera_info", 2);
    topdown_pub_ = nh.advertise<sensor_msgs::Image>("camera/image_topdown", 2);
    joints_pub_ = nh.advertise<sensor_msgs::JointState>("joint_states", 10);
    state_pub_ = nh.advertise<rope_msgs::RopeState>("rope/state_true", 10);
    markers_pub_ = nh.advertise<visualization_msgs::MarkerArray>("rope/markers", 2);
    if (use_sim_time_) clock_pub_ = nh.advertise<rosgraph_msgs::Clock>("/clock", 10);
    reset_srv_ = nh.advertiseService("sim/reset", &SimNode::onReset, this);
    grasp_srv_ = nh.advertiseService("panda/gripper/grasp", &SimNode::onGrasp, this);
    release_srv_ = nh.advertiseService("panda/gripper/release", &SimNode::onRelease, this);
    pause_srv_ = nh.advertiseService("sim/pause", &SimNode::onPause, this);
    action_server_.registerGoalCallback([this] { onGoal(); });
    action_server_.registerPreemptCallback([this] { onPreempt(); });
    action_server_.start();

    static_tf_.sendTransform(toTransform(base, "table", "panda_link0", ros::Time(0)));
    static_tf_.sendTransform(
        toTransform(camera_.pose_in_table, "table", "camera_optical", ros::Time(0)));
  }

  /// A new random rope after a failed simulation step (caller holds mutex_).
  void resetAfterInstability() {
    std::mt19937_64 rng(++seed_);
    world_->resetRandom(rng);
    stretched_since_s_ = -1.0;
  }

  void run() {
    const double dt = world_->params().time_step_s;
    ros::Time sim_time(1.0);  // with /use_sim_time the clock starts at 1 s
    double next_publish = 0.0, next_clock = 0.0;
    auto wall_start = std::chrono::steady_clock::now();
    double simulated = 0.0;
    std::optional<std::chrono::steady_clock::time_point> paused_at;
    while (ros::ok()) {
      // Paused (sim/pause): no physics, no clock, nothing published; the pacing resumes from
      // where it stopped instead of catching up the paused wall time.
      if (paused()) {
        if (!paused_at) paused_at = std::chrono::steady_clock::now();
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        continue;
      }
      if (paused_at) {
        wall_start += std::chrono::steady_clock::now() - *paused_at;
        paused_at.reset();
      }
      // A finished trajectory's result goes to the action server after mutex_ is released: the
      // server's own lock is held around onGoal/onPreempt, which take mutex_ (no lock inversion).
      std::optional<rope_msgs::FollowTrajectoryResult> finished;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (trajectory_active_) {
          const double t = world_->simTime() - trajectory_start_s_;
          q_ = trajectory_.sample(trajectory_from_, t);
          world_->setGripperPosition(kinematics_.tcpPoseInTable(q_).translation());
          if (t >= trajectory_.duration()) finished = endTrajectory(0, "");
        }
        try {
          world_->step();
          if (stretched_since_s_ >= 0.0 && !world_->stretched()) stretched_since_s_ = -1.0;
        } catch (const RopeStretchError& error) {
          // Pulled too hard: the arm stops where it is (the trajectory is aborted) and the rope
          // stays as it lies; only a stretch that outlasts ~stretch_reset_s re-lays the rope.
          if (trajectory_active_) {
            ROS_ERROR_STREAM("trajectory stopped: " << error.what());
            finished = endTrajectory(-7, error.what());
          }
          if (stretched_since_s_ < 0.0) stretched_since_s_ = world_->simTime();
          if (world_->simTime() - stretched_since_s_ > stretch_reset_s_) {
            ROS_ERROR_STREAM("the rope stayed stretched for "
                             << stretch_reset_s_ << " s (~stretch_reset_s): " << error.what()
                             << "; resetting the rope");
            resetAfterInstability();
          }
        } catch (const RopeInstabilityError& error) {
          ROS_ERROR_STREAM("simulation unstable: " << error.what() << "; resetting the rope");
          if (trajectory_active_) finished = endTrajectory(-7, error.what());
          resetAfterInstability();
        }
        simulated += dt;
      }
      if (finished) {
        if (finished->error_code == 0)
          action_server_.setSucceeded(*finished);
        else
          action_server_.setAborted(*finished, finished->message);
      }
      if (use_sim_time_) {
        sim_time = ros::Time(1.0 + simulated);
        // Every subscriber of /clock handles each message: ~clock_rate_hz, not every physics step.
        if (simulated >= next_clock) {
          next_clock += 1.0 / clock_rate_hz_;
          rosgraph_msgs::Clock clock;
          clock.clock = sim_time;
          clock_pub_.publish(clock);
        }
      }
      if (simulated >= next_publish) {
        next_publish += 1.0 / rate_hz_;
        publish(use_sim_time_ ? sim_time : ros::Time::now());
      }
      if (real_time_factor_ > 0.0) {
        const auto due =
            wall_start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                             std::chrono::duration<double>(simulated / real_time_factor_));
        std::this_thread::sleep_until(due);
      }
    }
  }

 private:
  void publish(const ros::Time& stamp) {
    rope_common::Polyline nodes;
    rope_common::RopePoints state;
    JointVector q;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      nodes = world_->nodePositions();
      state = world_->state();
      q = q_;
    }
    joints_pub_.publish(toJointState(q, stamp));
    tf_.sendTransform(
        toTransform(kinematics_.baseInTable().inverse() * kinematics_.tcpPoseInTable(q),
                    "panda_link0", "panda_tcp", stamp));
    const rope_msgs::RopeState msg = rope_common::eigenToRopeState(state, stamp);
    state_pub_.publish(msg);
    if (markers_pub_.getNumSubscribers() > 0)
      markers_pub_.publish(rope_common::ropeStateMarkers(msg, "state_true", 0.0F, 0.8F, 0.0F,
                                                         2.0 * world_->params().radius_m));
    if (image_pub_.getNumSubscribers() > 0 || info_pub_.getNumSubscribers() > 0) {
      const cv::Mat image =
          renderer_->renderPerspective(nodes, appearance_, q, camera_, noise_rng_);
      image_pub_.publish(toImage(image, stamp, "camera_optical"));
      info_pub_.publish(toCameraInfo(camera_, stamp));
    }
    if (publish_topdown_ && topdown_pub_.getNumSubscribers() > 0)
      topdown_pub_.publish(
          toImage(renderer_->renderTopDown(nodes, appearance_, q, noise_rng_), stamp, "table"));
  }

  bool onReset(rope_msgs::ResetRope::Request& request, rope_msgs::ResetRope::Response& response) {
    std::lock_guard<std::mutex> lock(mutex_);
    try {
      if (request.state.points.empty()) {
        std::mt19937_64 rng(request.seed);
        world_->resetRandom(rng);
      } else {
        const rope_common::RopePoints points =
            rope_common::ropeStateToEigen(request.state, "ResetRope.state");
        world_->reset(points);
      }
    } catch (const std::exception& error) {
      response.success = false;
      response.message = error.what();
      ROS_ERROR_STREAM("/sim/reset refused: " << error.what());
      return true;
    }
    response.success = true;
    response.state = rope_common::eigenToRopeState(world_->state(), ros::Time::now());
    return true;
  }

  /// True while a pause is in force; a pause that outlived ~pause_timeout_s lapses (its caller
  /// may have died) with a warning.
  bool paused() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!paused_until_) return false;
    if (std::chrono::steady_clock::now() < *paused_until_) return true;
    paused_until_.reset();
    ROS_WARN_STREAM("sim/pause lapsed after " << pause_timeout_s_
                                              << " s (~pause_timeout_s); running again");
    return false;
  }

  bool onPause(std_srvs::SetBool::Request& request, std_srvs::SetBool::Response& response) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!request.data) {
      paused_until_.reset();
      response.success = true;
      response.message = "running";
      return true;
    }
    if (trajectory_active_) {
      response.success = false;
      response.message = "not paused: a trajectory is running";
      ROS_WARN_STREAM("sim/pause refused: " << response.message);
      return true;
    }
    paused_until_ = std::chrono::steady_clock::now() +
                    std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                        std::chrono::duration<double>(pause_timeout_s_));
    response.success = true;
    response.message =
        "paused for at most " + std::to_string(pause_timeout_s_) + " s (~pause_timeout_s)";
    return true;
  }

  bool onGrasp(rope_msgs::Grasp::Request&, rope_msgs::Grasp::Response& response) {
    std::lock_guard<std::mutex> lock(mutex_);
    const int node = world_->grasp(capture_radius_m_);
    response.grasped_node = static_cast<std::int16_t>(node);
    response.success = node >= 0;
    if (node < 0) {
      const Eigen::Vector3d tcp = world_->gripperPosition();
      const double nearest =
          (world_->nodePositions().rowwise() - tcp.transpose()).rowwise().norm().minCoeff();
      response.message = "no rope node between the fingers: the nearest is " +
                         std::to_string(nearest) + " m from the TCP (capture radius " +
                         std::to_string(capture_radius_m_) + " m)";
      ROS_WARN_STREAM("grasp: " << response.message);
    }
    return true;
  }

  bool onRelease(rope_msgs::Release::Request&, rope_msgs::Release::Response& response) {
    std::lock_guard<std::mutex> lock(mutex_);
    world_->release();
    response.success = true;
    return true;
  }

  void onGoal() {
    const auto goal = action_server_.acceptNewGoal();
    std::lock_guard<std::mutex> lock(mutex_);
    JointTrajectory trajectory;
    try {
      trajectory = trajectoryFromMsg(goal->trajectory);
    } catch (const std::invalid_argument& error) {
      return reject(-1, error.what());
    }
    const TrajectoryCheck check = trajectory.check(q_);
    if (!check.ok()) return reject(static_cast<int>(check.error), check.message);
    trajectory_ = trajectory;
    trajectory_from_ = q_;
    trajectory_start_s_ = world_->simTime();
    trajectory_active_ = true;
    if (paused_until_) {  // a paused world would hold the arm still: the motion lifts the pause
      paused_until_.reset();
      ROS_WARN("a trajectory arrived while paused: sim/pause lifted");
    }
  }

  void onPreempt() {
    // Called by the action server with its lock held (the same thread may take it again).
    std::lock_guard<std::mutex> lock(mutex_);
    if (trajectory_active_)
      action_server_.setPreempted(endTrajectory(-6, "preempted"), "preempted");
  }

  void reject(int code, const std::string& message) {
    ROS_ERROR_STREAM("follow_trajectory rejected: " << message);
    action_server_.setAborted(trajectoryResult(code, message), message);
  }

  // Called with mutex_ held: ends the running trajectory and returns its result.
  rope_msgs::FollowTrajectoryResult endTrajectory(int code, const std::string& message) {
    trajectory_active_ = false;
    return trajectoryResult(code, message);
  }

  ros::NodeHandle nh_;
  actionlib::SimpleActionServer<rope_msgs::FollowTrajectoryAction> action_server_;
  std::mutex mutex_;
  std::unique_ptr<RopeWorld> world_;
  PandaKinematics kinematics_;
  std::unique_ptr<CameraRenderer> renderer_;
  PerspectiveCamera camera_;
  Appearance appearance_;
  JointVector q_;
  JointTrajectory trajectory_;
  JointVector trajectory_from_;
  double trajectory_start_s_ = 0.0;
  bool trajectory_active_ = false;
  unsigned seed_ = 0;
  double stretch_reset_s_ = 5.0;     ///< how long a stretched rope is left alone before a reset
  double stretched_since_s_ = -1.0;  ///< world time the rope's stretch began (< 0: not stretched)
  double pause_timeout_s_ = 60.0;    ///< wall seconds a sim/pause lasts unless renewed or lifted
  std::optional<std::chrono::steady_clock::time_point> paused_until_;  ///< set while paused
  double rate_hz_ = 10.0, real_time_factor_ = 1.0, clock_rate_hz_ = 100.0, capture_radius_m_ = 0.02;
  bool publish_topdown_ = false, use_sim_time_ = false;
  std::mt19937_64 noise_rng_{7};
  ros::Publisher image_pub_, info_pub_, topdown_pub_, joints_pub_, state_pub_, markers_pub_,
      clock_pub_;
  ros::ServiceServer reset_srv_, grasp_srv_, release_srv_, pause_srv_;
  tf2_ros::TransformBroadcaster tf_;
  tf2_ros::StaticTransformBroadcaster static_tf_;
};

}  // namespace
}  // namespace panda_bullet_sim

int main(int argc, char** argv) {
  ros::init(argc, argv, "sim_node");
  ros::NodeHandle nh, pnh("~");
  try {
    panda_bullet_sim::SimNode node(nh, pnh);
    ros::AsyncSpinner spinner(2);
    spinner.start();
    node.run();
  } catch (const std::exception& error) {
    ROS_FATAL_STREAM("sim_node: " << error.what());
    return 1;
  }
  return 0;
}
