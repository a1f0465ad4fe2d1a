#include "rope_mpc/trial_controller.h"

#include <algorithm>
#include <sstream>
#include <stdexcept>

#include "rope_common/rope_geometry.h"

namespace rope_mpc {

std::string checkedPolicy(const std::string& policy) {
  if (policy != "mppi" && policy != "random_shooting" && policy != "greedy") {
    throw std::invalid_argument("~policy is '" + policy +
                                "', expected mppi, random_shooting or greedy");
  }
  return policy;
}

void TrialParams::validate() const {
  if (!(goal_tolerance_m >= 0.0))
    throw std::invalid_argument("~goal_tolerance_m is " + std::to_string(goal_tolerance_m) +
                                ", expected >= 0");
  if (max_steps < 0)
    throw std::invalid_argument("~max_steps is " + std::to_string(max_steps) + ", expected >= 0");
  if (max_failed_actions < 1)
    throw std::invalid_argument("~max_failed_actions is " + std::to_string(max_failed_actions) +
                                ", expected >= 1");
  if (!(max_planning_outage_s >= 0.0))
    throw std::invalid_argument("~max_planning_outage_s is " +
                                std::to_string(max_planning_outage_s) + ", expected >= 0");
  if (!(failed_grasp_radius_m >= 0.0))
    throw std::invalid_argument("~failed_grasp_radius_m is " +
                                std::to_string(failed_grasp_radius_m) + ", expected >= 0");
  if (failed_grasp_memory < 0)
    throw std::invalid_argument("~failed_grasp_memory is " + std::to_string(failed_grasp_memory) +
                                ", expected >= 0");
  checkedPolicy(policy);
}

TrialController::TrialController(TrialParams params) : params_(std::move(params)) {
  params_.validate();
}

void TrialController::startTrial(int max_steps, double goal_tolerance_m,
                                 const std::string& policy) {
  TrialParams next = params_;
  next.max_steps = max_steps;
  next.goal_tolerance_m = goal_tolerance_m;
  if (!policy.empty()) next.policy = policy;
  next.validate();
  params_ = next;
  steps_ = 0;
  failed_actions_ = 0;
  planning_failed_since_s_ = -1.0;
  done_ = false;
  stop_message_.clear();
}

TrialController::Assessment TrialController::assess(const rope_common::RopePoints& state,
                                                    const rope_common::RopePoints& goal) {
  Assessment result;
  result.average_m = rope_common::averageDeviation(state, goal);
  result.maximum_m = rope_common::maximumDeviation(state, goal);
  if (result.average_m < params_.goal_tolerance_m) {
    done_ = true;
    result.verdict = Verdict::kReached;
    result.message = "average deviation below ~goal_tolerance_m";
    return result;
  }
  if (steps_ >= params_.max_steps) {
    done_ = true;
    result.verdict = Verdict::kStopped;
    result.message = "~max_steps actions executed";
    return result;
  }
  for (auto& failed : failed_grasps_) --failed.second;
  failed_grasps_.erase(std::remove_if(failed_grasps_.begin(), failed_grasps_.end(),
                                      [](const auto& f) { return f.second < 0; }),
                       failed_grasps_.end());
  return result;
}

void TrialController::actionExecuted() {
  failed_actions_ = 0;
  ++steps_;
}

bool TrialController::actionFailed() {
  if (++failed_actions_ >= params_.max_failed_actions) {
    done_ = true;
    stop_message_ =
        std::to_string(failed_actions_) + " actions in a row failed (~max_failed_actions)";
  }
  return done_;
}

bool TrialController::planFailed(double now_s, const std::string& why) {
  if (planning_failed_since_s_ < 0.0) planning_failed_since_s_ = now_s;
  const double outage_s = now_s - planning_failed_since_s_;
  if (outage_s > params_.max_planning_outage_s) {
    done_ = true;
    std::ostringstream message;
    message.precision(3);
    message << "planning failed for " << outage_s
            << " s in a row (~max_planning_outage_s); the last time: " << why;
    stop_message_ = message.str();
  }
  return done_;
}

void TrialController::rememberFailedGrasp(const Eigen::Vector2d& point_m) {
  failed_grasps_.emplace_back(point_m, params_.failed_grasp_memory);
}

bool TrialController::nearFailedGrasp(const Eigen::Vector2d& point_m) const {
  return std::any_of(failed_grasps_.begin(), failed_grasps_.end(), [&](const auto& failed) {
    return (failed.first - point_m).norm() < params_.failed_grasp_radius_m;
  });
}

}  // namespace rope_mpc
