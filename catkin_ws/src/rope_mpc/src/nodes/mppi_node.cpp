// mppi_node: the closed loop's planner and executor. Subscribes rope/state and rope/goal, plans
// with MppiPlanner through the /dynamics/rollout service, publishes mppi/plan, mppi/status and
// rope/state_predicted, and executes the first actions of each plan with ActionExecutor through
// panda/follow_trajectory and the gripper services. Thin adapter: parameters, messages, the loop.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <mutex>
#include <optional>

#include <actionlib/client/simple_action_client.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <std_srvs/SetBool.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include "rope_common/rope_geometry.h"
#include "rope_common/node_params.h"
#include "rope_common/rope_msgs_conversions.h"
#include "rope_mpc/action_executor.h"
#include "rope_mpc/baseline_policies.h"
#include "rope_mpc/mppi_planner.h"
#include "rope_mpc/service_rollout_model.h"
#include "rope_msgs/ActionPlan.h"
#include "rope_msgs/FollowTrajectoryAction.h"
#include "rope_msgs/Grasp.h"
#include "rope_msgs/PlannerStatus.h"
#include "rope_msgs/Release.h"
#include "rope_msgs/Rollout.h"

namespace rope_mpc {
namespace {

using rope_common::RopePoints;
using Status = rope_msgs::PlannerStatus;

using panda_model::kJointNames;

template <typename T>
T param(ros::NodeHandle& pnh, const std::string& name, const T& fallback) {
  return rope_common::loggedParam(pnh, name, fallback);
}

/// ~pause_sim_while_planning: pauses the simulator (sim/pause) for its lifetime or until lift().
/// A simulator without the service, or one that refuses, is logged and the planner goes on.
class SimPause {
 public:
  explicit SimPause(ros::ServiceClient& client) : client_(client) {
    if (client_) paused_ = call(true);
  }
  ~SimPause() { lift(); }
  SimPause(const SimPause&) = delete;
  SimPause& operator=(const SimPause&) = delete;
  void lift() const {
    if (paused_) paused_ = !call(false);
  }

 private:
  bool call(bool pause) const {
    std_srvs::SetBool srv;
    srv.request.data = pause;
    if (!client_.call(srv)) {
      ROS_WARN_THROTTLE(60.0, "~pause_sim_while_planning: %s is not there; planning unpaused",
                        client_.getService().c_str());
      return false;
    }
    if (!srv.response.success) ROS_WARN_STREAM("sim/pause: " << srv.response.message);
    return srv.response.success;
  }
  ros::ServiceClient& client_;
  mutable bool paused_ = false;
};

class MppiNode {
 public:
  MppiNode(ros::NodeHandle& nh, ros::NodeHandle& pnh)
      : nh_(nh), tf_listener_(tf_buffer_), trajectory_client_(nh, "panda/follow_trajectory", true),
        model_(nh, "dynamics/rollout") {
    MppiParams mppi;
    mppi.candidates.max_action_m = param(pnh, "a_max_m", mppi.candidates.max_action_m);
    mppi.candidates.horizon = param(pnh, "horizon", mppi.candidates.horizon);
    mppi.lambda_m = param(pnh, "lambda_m", mppi.lambda_m);
    mppi.samples_per_node = param(pnh, "samples_per_node", mppi.samples_per_node);
    mppi.node_stride = param(pnh, "node_stride", mppi.node_stride);
    mppi.seed = static_cast<unsigned>(param(pnh, "seed", 0));
    mppi.validate();
    actions_per_plan_ = param(pnh, "actions_per_plan", 1);
    if (actions_per_plan_ < 1 || actions_per_plan_ > mppi.candidates.horizon) {
      throw std::invalid_argument("~actions_per_plan is " + std::to_string(actions_per_plan_) +
                                  ", expected 1..horizon (" +
                                  std::to_string(mppi.candidates.horizon) + ")");
    }
    goal_tolerance_m_ = param(pnh, "goal_tolerance_m", 0.02);
    max_steps_ = param(pnh, "max_steps", 100);

    if (!(goal_tolerance_m_ >= 0.0) || max_steps_ < 0) {
      throw std::invalid_argument("~goal_tolerance_m and ~max_steps must be >= 0");
    }
    settle_time_s_ = param(pnh, "settle_time_s", 1.0);
    retry_wait_s_ = param(pnh, "retry_wait_s", 1.0);
    // A policy that keeps choosing actions the arm cannot do (greedy on the same unreachable
    // node, say) would otherwise never end its trial: failures are not steps.
    max_failed_actions_ = param(pnh, "max_failed_actions", 20);
    if (max_failed_actions_ < 1)
      throw std::invalid_argument("~max_failed_actions is " + std::to_string(max_failed_actions_) + ", expected >= 1");
    execute_ = param(pnh, "execute", true);
    // In the simulator only: the world waits while the planner thinks (the rope lies still then
    // anyway), so the simulator and the estimators leave the CPU to the rollouts.
    if (param(pnh, "pause_sim_while_planning", false))
      pause_client_ = nh.serviceClient<std_srvs::SetBool>("sim/pause");
    ExecutorParams exec;
    exec.approach_height_m = param(pnh, "approach_height_m", exec.approach_height_m);
    exec.grasp_height_m = param(pnh, "grasp_height_m", exec.grasp_height_m);
    exec.lift_height_m = param(pnh, "lift_height_m", exec.lift_height_m);
    exec.control_rate_hz = param(pnh, "control_rate_hz", exec.control_rate_hz);
    exec.carry_speed_fraction = param(pnh, "carry_speed_fraction", exec.carry_speed_fraction);
    exec.descend_speed_fraction = param(pnh, "descend_speed_fraction", exec.descend_speed_fraction);
    exec.validate();
    double workspace_m = 1.0;
    nh.param("/workspace_m", workspace_m, 1.0);
    half_workspace_m_ = workspace_m / 2.0;

    executor_ = std::make_unique<ActionExecutor>(panda_model::PandaKinematics(baseInTable()), exec);
    // Where a grasp just found no rope, or the executor refused to go, is left out for the next
    // ~failed_grasp_memory plans: the estimate there is likely wrong, and the same plan again
    // would fail the same way.
    failed_radius_m_ = param(pnh, "failed_grasp_radius_m", 0.03);
    failed_memory_ = param(pnh, "failed_grasp_memory", 3);
    const MppiPlanner::Reachable reachable = [this](const Eigen::Vector2d& p) {
      for (const auto& failed : failed_points_)
        if ((failed.first - p).norm() < failed_radius_m_) return false;
      return executor_->reachable(p);
    };
    planner_ = std::make_unique<MppiPlanner>(mppi, reachable);
    // The baselines of the experiment, with the same sample count and horizon as MPPI.
    int candidates = 0;
    for (int i = 0; i < rope_common::kNumRopePoints; i += mppi.node_stride) ++candidates;
    if ((rope_common::kNumRopePoints - 1) % mppi.node_stride != 0) ++candidates;
    random_shooting_ = std::make_unique<RandomShootingPlanner>(
        candidates * mppi.samples_per_node, mppi.candidates, mppi.seed, reachable);
    reachable_ = reachable;
    max_action_m_ = mppi.candidates.max_action_m;
    policy_ = checkedPolicy(param<std::string>(pnh, "policy", "mppi"));

    plan_pub_ = nh.advertise<rope_msgs::ActionPlan>("mppi/plan", 5);
    status_pub_ = nh.advertise<Status>("mppi/status", 20, true);
    predicted_pub_ = nh.advertise<rope_msgs::RopeState>("rope/state_predicted", 5);
    state_sub_ = nh.subscribe("rope/state", 5, &MppiNode::onState, this);
    goal_sub_ = nh.subscribe("rope/goal", 1, &MppiNode::onGoal, this);
    joints_sub_ = nh.subscribe("joint_states", 5, &MppiNode::onJoints, this);
    publishStatus(Status::IDLE, "waiting for a state and a goal");
  }

  void run() {
    ros::WallRate idle(20.0);
    while (ros::ok()) {
      std::optional<RopePoints> state, goal;
      ros::Time stamp;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (state_ && state_stamp_ >= observe_after_) state = state_, stamp = state_stamp_;
        if (goal_) goal = goal_;
      }
      if (!state || !goal || done_) {
        idle.sleep();
        continue;
      }
      step(*state, stamp, *goal);
    }
  }

 private:
  /// panda_link0 in `table` from tf (the simulator publishes it; a calibration on the robot).
  Eigen::Isometry3d baseInTable() {
    const geometry_msgs::TransformStamped t =
        tf_buffer_.lookupTransform("table", "panda_link0", ros::Time(0), ros::Duration(30.0));
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation() << t.transform.translation.x, t.transform.translation.y,
        t.transform.translation.z;
    const auto& r = t.transform.rotation;
    pose.linear() = Eigen::Quaterniond(r.w, r.x, r.y, r.z).toRotationMatrix();
    ROS_INFO_STREAM("panda_link0 in table: (" << pose.translation().transpose() << ") m");
    return pose;
  }

  void onState(const rope_msgs::RopeState& msg) {
    try {
      const RopePoints points = rope_common::ropeStateToEigen(msg, "rope/state");
      std::lock_guard<std::mutex> lock(mutex_);
      state_ = points;
      state_stamp_ = msg.header.stamp;
    } catch (const rope_common::MessageError& error) {
      ROS_ERROR_THROTTLE(5.0, "dropped a state: %s", error.what());
    }
  }

  void onGoal(const rope_msgs::RopeState& msg) {
    if (msg.points.empty()) {  // no points: no goal (a trial that ends cancels its goal)
      {
        std::lock_guard<std::mutex> lock(mutex_);
        goal_.reset();
      }
      ROS_INFO("goal cleared");
      publishStatus(Status::IDLE, "goal cleared");
      return;
    }
    try {
      const RopePoints points = rope_common::ropeStateToEigen(msg, "rope/goal");
      const double outside = points.cwiseAbs().maxCoeff();
      if (outside > half_workspace_m_) {
        throw rope_common::MessageError("rope/goal.points reach " + std::to_string(outside) +
                                        " m from the table centre, outside the workspace (half side " +
                                        std::to_string(half_workspace_m_) + " m)");
      }
      // Re-read with each goal, so that a trial can set its own budget and tolerance.
      ros::NodeHandle pnh("~");
      int max_steps = max_steps_;
      double tolerance = goal_tolerance_m_;
      std::string policy;
      pnh.getParam("max_steps", max_steps);
      pnh.getParam("goal_tolerance_m", tolerance);
      if (pnh.getParam("policy", policy)) {
        try {
          checkedPolicy(policy);
        } catch (const std::invalid_argument& error) {
          throw rope_common::MessageError(std::string("goal not taken: ") + error.what());
        }
      }
      max_steps_ = max_steps;
      goal_tolerance_m_ = tolerance;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        goal_ = points;
        if (!policy.empty()) policy_ = policy;
        steps_ = 0;
        failed_actions_ = 0;
        done_ = false;
        // The first plan starts from an observation made after the goal came (a trial resets
        // the rope just before: what the estimators said earlier is stale).
        observe_after_ = ros::Time::now() + ros::Duration(settle_time_s_);
      }
      ROS_INFO("new goal (~policy %s, ~max_steps %d, ~goal_tolerance_m %g)",
               policy.empty() ? "unchanged" : policy.c_str(), max_steps_.load(), goal_tolerance_m_.load());
      publishStatus(Status::IDLE, "new goal");
    } catch (const rope_common::MessageError& error) {
      ROS_ERROR("goal rejected: %s", error.what());
      publishStatus(Status::FAILED, std::string("goal rejected: ") + error.what());
    }
  }

  void onJoints(const sensor_msgs::JointState& msg) {
    panda_model::JointVector q;
    for (int j = 0; j < panda_model::kPandaJoints; ++j) {
      const auto found = std::find(msg.name.begin(), msg.name.end(), kJointNames[j]);
      if (found == msg.name.end() || msg.position.size() != msg.name.size()) {
        ROS_ERROR_THROTTLE(5.0, "dropped joint_states: %s missing or positions of the wrong length",
                           kJointNames[j]);
        return;
      }
      q[j] = msg.position[static_cast<std::size_t>(found - msg.name.begin())];
    }
    if (!q.allFinite()) return;
    std::lock_guard<std::mutex> lock(mutex_);
    joints_ = q;
  }

  void step(const RopePoints& state, const ros::Time& stamp, const RopePoints& goal_any) {
    const RopePoints goal = orientGoal(state, goal_any);
    average_m_ = rope_common::averageDeviation(state, goal);
    maximum_m_ = rope_common::maximumDeviation(state, goal);
    if (average_m_ < goal_tolerance_m_) {
      done_ = true;
      publishStatus(Status::REACHED, "average deviation below ~goal_tolerance_m");
      return;
    }
    if (steps_ >= max_steps_) {
      done_ = true;
      publishStatus(Status::STOPPED, "~max_steps actions executed");
      return;
    }
    publishStatus(Status::PLANNING, "");
    for (auto& failed : failed_points_) --failed.second;
    failed_points_.erase(std::remove_if(failed_points_.begin(), failed_points_.end(),
                                        [](const auto& f) { return f.second < 0; }),
                         failed_points_.end());
    const ros::WallTime started = ros::WallTime::now();
    Plan plan;
    ServiceRolloutModel::States predicted;
    const SimPause pause(pause_client_);
    try {
      std::string policy;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        policy = policy_;
      }
      if (policy == "mppi") plan = planner_->plan(state, goal, model_);
      else if (policy == "random_shooting") plan = random_shooting_->plan(state, goal, model_);
      else plan = greedyPlan(state, goal, max_action_m_, reachable_);
      predicted = model_.states(state, plan.grasp_node, plan.actions);
    } catch (const std::exception& error) {
      planning_time_s_ = (ros::WallTime::now() - started).toSec();
      fail(std::string("planning failed: ") + error.what());
      return;
    }
    planning_time_s_ = (ros::WallTime::now() - started).toSec();
    pause.lift();
    publishPlan(plan, predicted, stamp);
    if (!execute_) {
      // Plan-only mode (a dry run on the robot): wait for the next observation.
      std::lock_guard<std::mutex> lock(mutex_);
      observe_after_ = stamp + ros::Duration(1e-6);
      return;
    }
    for (int a = 0; a < actions_per_plan_; ++a) {
      const RopePoints& before = a == 0 ? state : predicted[a - 1];
      if (!executeAction(before, plan.grasp_node, plan.actions.row(a).transpose())) {
        if (++failed_actions_ >= max_failed_actions_) {
          done_ = true;
          publishStatus(Status::STOPPED, std::to_string(failed_actions_.load()) +
                                             " actions in a row failed (~max_failed_actions)");
        }
        return;
      }
      failed_actions_ = 0;
      ++steps_;
      predicted_pub_.publish(rope_common::eigenToRopeState(predicted[a], ros::Time::now()));
    }
    // The next plan starts from an image taken after the rope has settled.
    std::lock_guard<std::mutex> lock(mutex_);
    observe_after_ = ros::Time::now() + ros::Duration(settle_time_s_);
  }

  /// Plans every step of one action, then runs them; false (after reporting) on any failure.
  bool executeAction(const RopePoints& state, int node, const Eigen::Vector2d& displacement) {
    std::optional<panda_model::JointVector> q;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      q = joints_;
    }
    if (!q) return fail("no joint_states received: cannot plan the arm's motion"), false;
    const int prev = std::max(0, node - 1), next = std::min(rope_common::kNumRopePoints - 1, node + 1);
    const Eigen::Vector2d tangent = (state.row(next) - state.row(prev)).transpose();
    const double yaw = std::atan2(tangent.y(), tangent.x()) + M_PI / 2.0;  // fingers across the rope
    ExecutionPlan motion;
    try {
      motion = executor_->plan(state.row(node).transpose(), displacement, yaw, *q);
    } catch (const ExecutionError& error) {
      failed_points_.emplace_back(state.row(node).transpose(), failed_memory_);
      return fail(std::string("execution refused: ") + error.what()), false;
    }
    publishStatus(Status::EXECUTING, "node " + std::to_string(node));
    for (const ExecutionStep& s : motion.steps) {
      std::string problem;
      if (s.kind == ExecutionStep::Kind::kMove) problem = runTrajectory(s);
      else if (s.kind == ExecutionStep::Kind::kGrasp) problem = grasp();
      else problem = release();
      if (!problem.empty()) {
        if (s.kind == ExecutionStep::Kind::kGrasp) failed_points_.emplace_back(state.row(node).transpose(), failed_memory_);
        if (s.kind == ExecutionStep::Kind::kGrasp || s.name == "carry") release();  // let go of what is held
        clearArm();
        return fail(s.name + ": " + problem), false;
      }
    }
    return true;
  }

  /// After an action that failed part-way: the arm up and out of the camera's view, and the next
  /// plan from an image taken once the rope has settled (an image with the arm down over the
  /// rope misleads the estimate, and through tracking every estimate after it).
  void clearArm() {
    ros::Duration(0.6).sleep();  // (ROS time) a joint state from after the stop (2 Hz in the stack)
    std::optional<panda_model::JointVector> q;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      q = joints_;
    }
    if (q) {
      try {
        for (const ExecutionStep& s : executor_->clearOut(*q).steps) {
          const std::string problem = runTrajectory(s);
          if (!problem.empty()) {
            ROS_ERROR("clearing the arm after a failed action: %s: %s", s.name.c_str(), problem.c_str());
            break;
          }
        }
      } catch (const ExecutionError& error) {
        ROS_ERROR("clearing the arm after a failed action: %s", error.what());
      }
    }
    std::lock_guard<std::mutex> lock(mutex_);
    observe_after_ = ros::Time::now() + ros::Duration(settle_time_s_);
  }

  std::string runTrajectory(const ExecutionStep& s) {
    // A wall-clock deadline: on sim time, simulated seconds can pass much faster than the
    // connection to the server is made.
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(10.0);
    while (!trajectory_client_.waitForServer(ros::Duration(0.1))) {
      if (ros::WallTime::now() > deadline || !ros::ok()) {
        return "the action server panda/follow_trajectory is not there (10 s)";
      }
    }
    rope_msgs::FollowTrajectoryGoal goal;
    goal.trajectory.joint_names.assign(kJointNames, kJointNames + panda_model::kPandaJoints);
    for (const auto& point : s.trajectory.points()) {
      trajectory_msgs::JointTrajectoryPoint p;
      p.positions.assign(point.positions.data(), point.positions.data() + panda_model::kPandaJoints);
      p.velocities = point.velocities;
      p.time_from_start = ros::Duration(point.time_from_start_s);
      goal.trajectory.points.push_back(p);
    }
    const ros::Duration timeout(s.trajectory.duration() + 10.0);
    const actionlib::SimpleClientGoalState done = trajectory_client_.sendGoalAndWait(goal, timeout);
    if (done != actionlib::SimpleClientGoalState::SUCCEEDED) {
      const auto result = trajectory_client_.getResult();
      std::string why = result && !result->message.empty() ? result->message : done.toString();
      if (result) why += " (error_code " + std::to_string(result->error_code) + ")";
      return "the trajectory was not executed: " + why;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    joints_ = s.trajectory.points().back().positions;
    return "";
  }

  std::string grasp() {
    rope_msgs::Grasp srv;
    srv.request.width_m = 0.0;
    srv.request.force_n = 20.0;
    if (!ros::service::call("panda/gripper/grasp", srv)) return "the grasp service did not answer";
    return srv.response.success ? "" : srv.response.message;
  }

  std::string release() {
    rope_msgs::Release srv;
    srv.request.width_m = 0.08;
    if (!ros::service::call("panda/gripper/release", srv)) return "the release service did not answer";
    return srv.response.success ? "" : srv.response.message;
  }

  /// Reports a failed step and waits ~retry_wait_s (wall) before the loop plans again.
  void fail(const std::string& message) {
    ROS_ERROR("%s", message.c_str());
    publishStatus(Status::FAILED, message);
    ros::WallDuration(retry_wait_s_).sleep();
  }

  void publishPlan(const Plan& plan, const ServiceRolloutModel::States& predicted,
                   const ros::Time& stamp) {
    rope_msgs::ActionPlan msg;
    msg.header.stamp = stamp;
    msg.header.frame_id = "table";
    for (int t = 0; t < plan.actions.rows(); ++t) {
      rope_common::RopeActionData action;
      action.grasp_node = plan.grasp_node;
      action.displacement_m = plan.actions.row(t).transpose();
      msg.actions.push_back(rope_common::ropeActionToMsg(action));
      msg.predicted_states.push_back(rope_common::eigenToRopeState(predicted[t], stamp));
    }
    msg.predicted_cost = static_cast<float>(plan.predicted_cost);
    plan_pub_.publish(msg);
  }

  void publishStatus(std::uint8_t state, const std::string& message) {
    Status status;
    status.header.stamp = ros::Time::now();
    status.state = state;
    status.step = static_cast<std::uint32_t>(steps_);
    status.average_deviation_m = static_cast<float>(average_m_);
    status.maximum_deviation_m = static_cast<float>(maximum_m_);
    status.planning_time_s = static_cast<float>(planning_time_s_);
    status.message = message;
    status_pub_.publish(status);
  }

  /// The policy name if it is one mppi_node knows; throws std::invalid_argument otherwise.
  static std::string checkedPolicy(const std::string& policy) {
    if (policy != "mppi" && policy != "random_shooting" && policy != "greedy") {
      throw std::invalid_argument("~policy is '" + policy + "', expected mppi, random_shooting or greedy");
    }
    return policy;
  }

  ros::NodeHandle nh_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  actionlib::SimpleActionClient<rope_msgs::FollowTrajectoryAction> trajectory_client_;
  ServiceRolloutModel model_;
  std::unique_ptr<ActionExecutor> executor_;
  std::unique_ptr<MppiPlanner> planner_;
  std::unique_ptr<RandomShootingPlanner> random_shooting_;
  MppiPlanner::Reachable reachable_;
  std::vector<std::pair<Eigen::Vector2d, int>> failed_points_;  // (table point, plans left)
  double failed_radius_m_ = 0.03;
  int failed_memory_ = 3;
  double max_action_m_ = 0.03;
  std::string policy_ = "mppi";  // guarded by mutex_: the goal callback sets it with the goal
  int actions_per_plan_ = 1;
  std::atomic<int> max_steps_{100};
  std::atomic<double> goal_tolerance_m_{0.02};
  double settle_time_s_ = 1.0, retry_wait_s_ = 1.0, half_workspace_m_ = 0.5;
  bool execute_ = true;

  std::mutex mutex_;  // guards what the callbacks write: state_, goal_, joints_, observe_after_, policy_
  std::optional<RopePoints> state_, goal_;
  ros::Time state_stamp_, observe_after_;
  std::optional<panda_model::JointVector> joints_;
  std::atomic<int> steps_{0};
  ros::ServiceClient pause_client_;  ///< sim/pause, with ~pause_sim_while_planning only
  std::atomic<int> failed_actions_{0};  ///< failed actions since the last one executed
  int max_failed_actions_ = 20;
  std::atomic<bool> done_{false};
  double average_m_ = NAN, maximum_m_ = NAN, planning_time_s_ = 0.0;

  ros::Publisher plan_pub_, status_pub_, predicted_pub_;
  ros::Subscriber state_sub_, goal_sub_, joints_sub_;
};

}  // namespace
}  // namespace rope_mpc

int main(int argc, char** argv) {
  ros::init(argc, argv, "mppi_node");
  ros::NodeHandle nh, pnh("~");
  try {
    ros::AsyncSpinner spinner(2);
    spinner.start();
    rope_mpc::MppiNode node(nh, pnh);
    node.run();
  } catch (const std::exception& error) {
    ROS_FATAL_STREAM("mppi_node: " << error.what());
    return 1;
  }
  return 0;
}
