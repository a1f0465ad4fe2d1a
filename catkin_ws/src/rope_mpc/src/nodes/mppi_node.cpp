// mppi_node: the closed loop's planner and executor. Subscribes rope/state and rope/goal, plans
// with MppiPlanner through the /dynamics/rollout service, publishes mppi/plan, mppi/status,
// rope/state_predicted and executor/action (the TCP path each action took), and executes the
// first actions of each plan with ActionExecutor through panda/follow_trajectory and the gripper
// services. Thin adapter: parameters, messages, the loop; when a trial ends is TrialController's.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>

#include <ros/ros.h>

#include "rope_common/node_params.h"
#include "rope_common/rope_geometry.h"
#include "rope_common/rope_msgs_conversions.h"
#include "rope_mpc/action_executor.h"
#include "rope_mpc/arm_client.h"
#include "rope_mpc/baseline_policies.h"
#include "rope_mpc/mppi_planner.h"
#include "rope_mpc/service_rollout_model.h"
#include "rope_mpc/trial_controller.h"
#include "rope_msgs/ActionPlan.h"
#include "rope_msgs/ExecutedAction.h"
#include "rope_msgs/PlannerStatus.h"
#include "rope_msgs/Rollout.h"

namespace rope_mpc {
namespace {

using rope_common::RopePoints;
using Status = rope_msgs::PlannerStatus;

// Ctrl-C or SIGTERM: the loop ends after stopping the arm (the trajectory under way cancelled,
// the rope let go) while ROS is still up; roscpp's own handler would shut ROS down first.
std::atomic<bool> g_stop_requested{false};
void onStopSignal(int) { g_stop_requested = true; }

using rope_common::above;
using rope_common::atLeast;

template <typename T>
T param(ros::NodeHandle& pnh, const std::string& name, const T& fallback,
        const rope_common::ParamCheck<T>& check = {}) {
  return rope_common::loggedParam(pnh, name, fallback, check);
}

class MppiNode {
 public:
  MppiNode(ros::NodeHandle& nh, ros::NodeHandle& pnh)
      : nh_(nh), arm_(nh), model_(nh, "dynamics/rollout") {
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
    TrialParams trial;
    trial.goal_tolerance_m = param(pnh, "goal_tolerance_m", trial.goal_tolerance_m);
    trial.max_steps = param(pnh, "max_steps", trial.max_steps);
    settle_time_s_ = param(pnh, "settle_time_s", 1.0, atLeast(0.0));
    // A state that arrived longer ago than this (wall) is not planned on, and a wait for a fresh
    // one longer than this is reported STALE.
    stale_after_s_ = param(pnh, "stale_after_s", 1.0, above(0.0));
    retry_wait_s_ = param(pnh, "retry_wait_s", 1.0, above(0.0));
    // A policy that keeps choosing actions the arm cannot do (greedy on the same unreachable
    // node, say) would otherwise never end its trial: failures are not steps.
    trial.max_failed_actions = param(pnh, "max_failed_actions", trial.max_failed_actions);
    // Planning failures (the dynamics server dead or hung) end a trial after this long in a row.
    trial.max_planning_outage_s =
        param(pnh, "max_planning_outage_s", trial.max_planning_outage_s, atLeast(0.0));
    // Wall-time bounds on the calls to the other nodes (a hung server would hold the loop).
    model_.setTimeout(param(pnh, "rollout_timeout_s", 30.0, above(0.0)));
    service_timeout_s_ = param(pnh, "service_timeout_s", 10.0, above(0.0));
    arm_.setServiceTimeout(service_timeout_s_);
    execute_ = param(pnh, "execute", true);
    // In the simulator only: the world waits while the planner thinks (the rope lies still then
    // anyway), so the simulator and the estimators leave the CPU to the rollouts.
    if (param(pnh, "pause_sim_while_planning", false)) pause_service_ = "sim/pause";
    ExecutorParams exec;
    exec.approach_height_m = param(pnh, "approach_height_m", exec.approach_height_m);
    exec.grasp_height_m = param(pnh, "grasp_height_m", exec.grasp_height_m);
    exec.lift_height_m = param(pnh, "lift_height_m", exec.lift_height_m);
    exec.control_rate_hz = param(pnh, "control_rate_hz", exec.control_rate_hz);
    exec.carry_speed_fraction = param(pnh, "carry_speed_fraction", exec.carry_speed_fraction);
    exec.descend_speed_fraction = param(pnh, "descend_speed_fraction", exec.descend_speed_fraction);
    exec.validate();
    half_workspace_m_ = param(nh, "/workspace_m", 1.0, above(0.0)) / 2.0;
    // Where a grasp just found no rope, or the executor refused to go, is left out for the next
    // ~failed_grasp_memory plans: the estimate there is likely wrong, and the same plan again
    // would fail the same way.
    trial.failed_grasp_radius_m = param(pnh, "failed_grasp_radius_m", trial.failed_grasp_radius_m);
    trial.failed_grasp_memory = param(pnh, "failed_grasp_memory", trial.failed_grasp_memory);
    trial.policy = param<std::string>(pnh, "policy", trial.policy);
    rope_common::rejectUnknownParams(pnh);
    trial_ = std::make_unique<TrialController>(trial);  // checks the trial's parameters

    // Waits for the arm's base in TF (30 s at most).
    executor_ =
        std::make_unique<ActionExecutor>(panda_model::PandaKinematics(arm_.baseInTable()), exec);
    const MppiPlanner::Reachable reachable = [this](const Eigen::Vector2d& p) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (trial_->nearFailedGrasp(p)) return false;
      }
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

    plan_pub_ = nh.advertise<rope_msgs::ActionPlan>("mppi/plan", 5);
    status_pub_ = nh.advertise<Status>("mppi/status", 20, true);
    predicted_pub_ = nh.advertise<rope_msgs::RopeState>("rope/state_predicted", 5);
    executed_pub_ = nh.advertise<rope_msgs::ExecutedAction>("executor/action", 10);
    state_sub_ = nh.subscribe("rope/state", 5, &MppiNode::onState, this);
    goal_sub_ = nh.subscribe("rope/goal", 1, &MppiNode::onGoal, this);
    publishStatus(Status::IDLE, "waiting for a state and a goal");
  }

  void run() {
    ros::WallRate idle(20.0);
    std::optional<ros::WallTime> waiting_since;  // for a fresh state, with a trial going
    bool stale_reported = false;
    while (ros::ok() && !g_stop_requested) {
      std::optional<RopePoints> state, goal;
      ros::Time stamp, observe_after;
      bool done = false;
      double age_s = 0.0;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        age_s = (ros::WallTime::now() - state_wall_).toSec();
        if (state_ && state_stamp_ >= observe_after_ && age_s <= stale_after_s_)
          state = state_, stamp = state_stamp_;
        if (goal_) goal = goal_;
        done = trial_->done();
        observe_after = observe_after_;
      }
      if (!goal || done || ros::Time::now() < observe_after) {
        waiting_since.reset();  // nothing to plan for, or the rope still settling
        stale_reported = false;
        idle.sleep();
        continue;
      }
      if (!state) {
        if (!waiting_since) waiting_since = ros::WallTime::now();
        const double waited_s = (ros::WallTime::now() - *waiting_since).toSec();
        if (waited_s > stale_after_s_ && !stale_reported) {
          std::ostringstream message;
          message.precision(3);
          message << "stale: no fresh rope/state for " << waited_s
                  << " s of wall time (~stale_after_s " << stale_after_s_
                  << "); not planning until states come again";
          ROS_WARN("%s", message.str().c_str());
          publishStatus(Status::STALE, message.str());
          stale_reported = true;
        }
        idle.sleep();
        continue;
      }
      if (stale_reported) ROS_INFO("fresh rope/state again: planning");
      waiting_since.reset();
      stale_reported = false;
      step(*state, stamp, *goal);
    }
  }

 private:
  void onState(const rope_msgs::RopeState& msg) {
    try {
      const RopePoints points = rope_common::ropeStateToEigen(msg, "rope/state");
      std::lock_guard<std::mutex> lock(mutex_);
      state_ = points;
      state_stamp_ = msg.header.stamp;
      state_wall_ = ros::WallTime::now();
    } catch (const rope_common::MessageError& error) {
      ROS_ERROR_THROTTLE(5.0, "dropped a state: %s", error.what());
    }
  }

  void onGoal(const rope_msgs::RopeState& msg) {
    if (msg.points.empty()) {  // no points: no goal (a trial that ends cancels its goal)
      {
        std::lock_guard<std::mutex> lock(mutex_);
        goal_.reset();
        ++goal_generation_;  // an action under way stops
      }
      ROS_INFO("goal cleared");
      publishStatus(Status::IDLE, "goal cleared");
      return;
    }
    try {
      const RopePoints points = rope_common::ropeStateToEigen(msg, "rope/goal");
      const double outside = points.cwiseAbs().maxCoeff();
      if (outside > half_workspace_m_) {
        throw rope_common::MessageError(
            "rope/goal.points reach " + std::to_string(outside) +
            " m from the table centre, outside the workspace (half side " +
            std::to_string(half_workspace_m_) + " m)");
      }
      // Re-read with each goal, so that a trial can set its own budget and tolerance.
      ros::NodeHandle pnh("~");
      std::string policy;
      int max_steps = 0;
      double tolerance = 0.0;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        max_steps = trial_->maxSteps();
        tolerance = trial_->goalToleranceM();
      }
      try {
        max_steps = rope_common::loggedParam(pnh, "max_steps", max_steps);
        tolerance = rope_common::loggedParam(pnh, "goal_tolerance_m", tolerance);
        policy = rope_common::loggedParam(pnh, "policy", policy);
      } catch (const rope_common::ParamError& error) {
        throw rope_common::MessageError(std::string("goal not taken: ") + error.what());
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        try {
          trial_->startTrial(max_steps, tolerance, policy);
        } catch (const std::invalid_argument& error) {
          throw rope_common::MessageError(std::string("goal not taken: ") + error.what());
        }
        goal_ = points;
        ++goal_generation_;
        // The first plan starts from an observation made after the goal came (a trial resets
        // the rope just before: what the estimators said earlier is stale).
        observe_after_ = ros::Time::now() + ros::Duration(settle_time_s_);
      }
      ROS_INFO("new goal (~policy %s, ~max_steps %d, ~goal_tolerance_m %g)",
               policy.empty() ? "unchanged" : policy.c_str(), max_steps, tolerance);
      publishStatus(Status::IDLE, "new goal");
    } catch (const rope_common::MessageError& error) {
      ROS_ERROR("goal rejected: %s", error.what());
      publishStatus(Status::FAILED, std::string("goal rejected: ") + error.what());
    }
  }

  void step(const RopePoints& state, const ros::Time& stamp, const RopePoints& goal_any) {
    const RopePoints goal = orientGoal(state, goal_any);
    TrialController::Assessment assessment;
    std::string policy;
    std::uint64_t generation = 0;  // the goal this step works for
    {
      std::lock_guard<std::mutex> lock(mutex_);
      assessment = trial_->assess(state, goal);
      policy = trial_->policy();
      generation = goal_generation_;
    }
    average_m_ = assessment.average_m;
    maximum_m_ = assessment.maximum_m;
    if (assessment.verdict == TrialController::Verdict::kReached) {
      publishStatus(Status::REACHED, assessment.message);
      return;
    }
    if (assessment.verdict == TrialController::Verdict::kStopped) {
      publishStatus(Status::STOPPED, assessment.message);
      return;
    }
    publishStatus(Status::PLANNING, "");
    const ros::WallTime started = ros::WallTime::now();
    Plan plan;
    ServiceRolloutModel::States predicted;
    const SimPause pause(nh_, pause_service_, service_timeout_s_);
    try {
      if (policy == "mppi")
        plan = planner_->plan(state, goal, model_);
      else if (policy == "random_shooting")
        plan = random_shooting_->plan(state, goal, model_);
      else
        plan = greedyPlan(state, goal, max_action_m_, reachable_);
      predicted = model_.states(state, plan.grasp_node, plan.actions);
    } catch (const std::exception& error) {
      planning_time_s_ = (ros::WallTime::now() - started).toSec();
      const std::string message = std::string("planning failed: ") + error.what();
      report(message);
      std::string stopped;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (trial_->planFailed(ros::WallTime::now().toSec(), message))
          stopped = trial_->stopMessage();
      }
      if (!stopped.empty()) {
        ROS_ERROR("trial ended: %s", stopped.c_str());
        publishStatus(Status::STOPPED, stopped);
        return;
      }
      ros::WallDuration(retry_wait_s_).sleep();
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      trial_->planMade();
    }
    planning_time_s_ = (ros::WallTime::now() - started).toSec();
    pause.lift();
    // Cleared or replaced while planning, or the node stopping: not executed.
    if (g_stop_requested || goalChanged(generation)) return;
    plan_pub_.publish(toActionPlan(plan, predicted, stamp));
    if (!execute_) {
      // Plan-only mode (a dry run on the robot): wait for the next observation.
      std::lock_guard<std::mutex> lock(mutex_);
      observe_after_ = stamp + ros::Duration(1e-6);
      return;
    }
    for (int a = 0; a < actions_per_plan_; ++a) {
      const RopePoints& before = a == 0 ? state : predicted[a - 1];
      if (!executeAction(before, plan.grasp_node, plan.actions.row(a).transpose(), generation)) {
        if (g_stop_requested || goalChanged(generation)) return;  // stopped: not a failure
        std::string stopped;
        {
          std::lock_guard<std::mutex> lock(mutex_);
          if (trial_->actionFailed()) stopped = trial_->stopMessage();
        }
        if (!stopped.empty()) publishStatus(Status::STOPPED, stopped);
        return;
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        trial_->actionExecuted();
      }
      predicted_pub_.publish(rope_common::eigenToRopeState(predicted[a], ros::Time::now()));
    }
    // The next plan starts from an image taken after the rope has settled.
    std::lock_guard<std::mutex> lock(mutex_);
    observe_after_ = ros::Time::now() + ros::Duration(settle_time_s_);
  }

  /// Plans every step of one action, then runs them; false (after reporting) on any failure.
  bool goalChanged(std::uint64_t generation) {
    std::lock_guard<std::mutex> lock(mutex_);
    return goal_generation_ != generation;
  }

  /// `generation`: the goal the action is for; when it is cleared or replaced, the arm stops
  /// (the trajectory under way is cancelled), lets go and the action ends, false.
  bool executeAction(const RopePoints& state, int node, const Eigen::Vector2d& displacement,
                     std::uint64_t generation) {
    const std::optional<panda_model::JointVector> q = arm_.joints();
    if (!q) return fail("no joint_states received: cannot plan the arm's motion"), false;
    const int prev = std::max(0, node - 1),
              next = std::min(rope_common::kNumRopePoints - 1, node + 1);
    const Eigen::Vector2d tangent = (state.row(next) - state.row(prev)).transpose();
    const double yaw =
        std::atan2(tangent.y(), tangent.x()) + M_PI / 2.0;  // fingers across the rope
    ExecutionPlan motion;
    try {
      motion = executor_->plan(state.row(node).transpose(), displacement, yaw, *q);
    } catch (const ExecutionError& error) {
      rememberFailedGrasp(state.row(node).transpose());
      return fail(std::string("execution refused: ") + error.what()), false;
    }
    publishStatus(Status::EXECUTING, "node " + std::to_string(node));
    const std::function<bool()> cancelled = [this, generation] {
      return g_stop_requested || goalChanged(generation);
    };
    bool holding = false;  // the rope, between a grasp and its release
    ExecutedPath path;     // what the arm did, for executor/action
    for (const ExecutionStep& s : motion.steps) {
      const double sent = ros::Time::now().toSec();
      const std::string problem =
          cancelled() ? "the goal was cleared or replaced" : arm_.run(s, cancelled);
      if (problem.empty()) path.record(s, sent, ros::Time::now().toSec());
      if (!problem.empty() && cancelled()) {
        ROS_WARN("%s: stopped, %s", s.name.c_str(),
                 g_stop_requested ? "the node is stopping" : "the goal was cleared or replaced");
        if (holding || s.kind == ExecutionStep::Kind::kGrasp) {
          const std::string released = arm_.release();  // nothing held once stopped
          if (!released.empty()) ROS_ERROR("releasing after a stop: %s", released.c_str());
        }
        // Out of the camera's view and back toward the ready pose, for whatever comes next (a
        // trial that ended mid-action left the arm low over the next trial's rope).
        if (!g_stop_requested) clearArm();
        return false;
      }
      if (problem.empty() && s.kind == ExecutionStep::Kind::kGrasp) holding = true;
      if (problem.empty() && s.kind == ExecutionStep::Kind::kRelease) holding = false;
      if (!problem.empty()) {
        // Reported at once: the clean-up below may wait on a simulator or arm that has stopped.
        report(s.name + ": " + problem);
        if (s.kind == ExecutionStep::Kind::kGrasp) rememberFailedGrasp(state.row(node).transpose());
        if (s.kind == ExecutionStep::Kind::kGrasp || s.name == "carry") {
          const std::string released = arm_.release();  // let go of what is held
          if (!released.empty()) ROS_ERROR("releasing after a failed action: %s", released.c_str());
        }
        clearArm();
        ros::WallDuration(retry_wait_s_).sleep();
        return false;
      }
    }
    if (path.complete()) publishExecuted(path, node, displacement);
    return true;
  }

  void publishExecuted(const ExecutedPath& path, int node, const Eigen::Vector2d& displacement) {
    rope_msgs::ExecutedAction msg;
    msg.header.stamp = ros::Time(path.origin());
    msg.header.frame_id = "table";
    {
      std::lock_guard<std::mutex> lock(mutex_);
      msg.step = static_cast<std::uint32_t>(trial_->steps());
    }
    msg.action.grasp_node = static_cast<std::int16_t>(node);
    msg.action.displacement_x_m = displacement.x();
    msg.action.displacement_y_m = displacement.y();
    msg.time_s = path.times();
    for (const Eigen::Vector3d& p : path.positions()) {
      geometry_msgs::Point point;
      point.x = p.x();
      point.y = p.y();
      point.z = p.z();
      msg.tcp_m.push_back(point);
    }
    msg.grasp_time_s = path.graspTime();
    msg.release_time_s = path.releaseTime();
    executed_pub_.publish(msg);
  }

  void rememberFailedGrasp(const Eigen::Vector2d& point_m) {
    std::lock_guard<std::mutex> lock(mutex_);
    trial_->rememberFailedGrasp(point_m);
  }

  /// After an action that failed part-way: the arm up and out of the camera's view, and the next
  /// plan from an image taken once the rope has settled (an image with the arm down over the
  /// rope misleads the estimate, and through tracking every estimate after it).
  void clearArm() {
    waitRosTime(0.6);  // a joint state from after the stop (2 Hz in the stack)
    const std::optional<panda_model::JointVector> q = arm_.joints();
    if (q) {
      try {
        for (const ExecutionStep& s : executor_->clearOut(*q).steps) {
          const std::string problem = arm_.runTrajectory(s);
          if (!problem.empty()) {
            ROS_ERROR("clearing the arm after a failed action: %s: %s", s.name.c_str(),
                      problem.c_str());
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

  /// Reports a failed step and waits ~retry_wait_s (wall) before the loop plans again.
  void fail(const std::string& message) {
    report(message);
    ros::WallDuration(retry_wait_s_).sleep();
  }

  /// A failed step, logged and in /mppi/status (FAILED).
  void report(const std::string& message) {
    ROS_ERROR("%s", message.c_str());
    publishStatus(Status::FAILED, message);
  }

  /// Until `seconds` of ROS time have passed, or 10 times that of wall time while the ROS clock
  /// stands still (a stopped simulator).
  static void waitRosTime(double seconds) {
    const ros::Time until = ros::Time::now() + ros::Duration(seconds);
    const ros::WallTime wall_until = ros::WallTime::now() + ros::WallDuration(10.0 * seconds);
    while (ros::ok() && ros::Time::now() < until && ros::WallTime::now() < wall_until)
      ros::WallDuration(0.01).sleep();
  }

  void publishStatus(std::uint8_t state, const std::string& message) {
    Status status;
    status.header.stamp = ros::Time::now();
    status.state = state;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      status.step = static_cast<std::uint32_t>(trial_->steps());
    }
    status.average_deviation_m = static_cast<float>(average_m_);
    status.maximum_deviation_m = static_cast<float>(maximum_m_);
    status.planning_time_s = static_cast<float>(planning_time_s_);
    status.message = message;
    status_pub_.publish(status);
  }

  ros::NodeHandle nh_;
  ArmClient arm_;
  ServiceRolloutModel model_;
  std::unique_ptr<ActionExecutor> executor_;
  std::unique_ptr<MppiPlanner> planner_;
  std::unique_ptr<RandomShootingPlanner> random_shooting_;
  MppiPlanner::Reachable reachable_;
  double max_action_m_ = 0.03;
  int actions_per_plan_ = 1;
  double settle_time_s_ = 1.0, retry_wait_s_ = 1.0, half_workspace_m_ = 0.5;
  double service_timeout_s_ = 10.0;  ///< gripper and sim/pause calls (wall seconds)
  bool execute_ = true;

  std::mutex mutex_;  // guards what the callbacks write: state_, goal_, observe_after_, trial_
  std::unique_ptr<TrialController> trial_;
  std::uint64_t goal_generation_ = 0;  ///< one more with each goal set or cleared
  std::optional<RopePoints> state_, goal_;
  ros::Time state_stamp_, observe_after_;
  ros::WallTime state_wall_;  ///< when the last valid state arrived
  double stale_after_s_ = 1.0;
  std::string pause_service_;  ///< sim/pause with ~pause_sim_while_planning, else ""
  double average_m_ = NAN, maximum_m_ = NAN, planning_time_s_ = 0.0;

  ros::Publisher plan_pub_, status_pub_, predicted_pub_, executed_pub_;
  ros::Subscriber state_sub_, goal_sub_;
};

}  // namespace
}  // namespace rope_mpc

int main(int argc, char** argv) {
  ros::init(argc, argv, "mppi_node", ros::init_options::NoSigintHandler);
  std::signal(SIGINT, rope_mpc::onStopSignal);
  std::signal(SIGTERM, rope_mpc::onStopSignal);
  ros::NodeHandle nh, pnh("~");
  try {
    ros::AsyncSpinner spinner(2);
    spinner.start();
    rope_mpc::MppiNode node(nh, pnh);
    node.run();
    if (rope_mpc::g_stop_requested) ROS_INFO("mppi_node: stopping (signal); the arm is stopped");
  } catch (const std::exception& error) {
    ROS_FATAL_STREAM("mppi_node: " << error.what());
    ros::shutdown();
    return 1;
  }
  ros::shutdown();
  return 0;
}
