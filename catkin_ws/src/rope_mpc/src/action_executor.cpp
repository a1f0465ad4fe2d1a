#include "rope_mpc/action_executor.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

namespace rope_mpc {
namespace {

using panda_model::JointVector;
using panda_model::kPandaJoints;

/// Larger joint steps between two samples are a jump between IK branches, not a motion.
constexpr double kMaxJointStepRad = 1.0;

void requireFinitePositive(double value, const std::string& field) {
  if (!(std::isfinite(value) && value > 0.0)) {
    std::ostringstream text;
    text << "executor parameter " << field << " is " << value << ", expected > 0";
    throw std::invalid_argument(text.str());
  }
}

void requireFraction(double value, const std::string& field) {
  if (!(value > 0.0 && value <= 1.0)) {
    std::ostringstream text;
    text << "executor parameter " << field << " is " << value << ", expected in (0, 1]";
    throw std::invalid_argument(text.str());
  }
}

/// The yaw equivalent to `yaw` for a parallel gripper (yaw + k pi) nearest `reference`.
double nearestGripperYaw(double yaw, double reference) {
  return yaw + M_PI * std::round((reference - yaw) / M_PI);
}

}  // namespace

void ExecutorParams::validate() const {
  requireFinitePositive(approach_height_m, "approach_height_m");
  if (!(std::isfinite(grasp_height_m) && grasp_height_m >= 0.0 &&
        grasp_height_m < approach_height_m)) {
    std::ostringstream text;
    text << "executor parameter grasp_height_m is " << grasp_height_m
         << ", expected in [0, approach_height_m = " << approach_height_m << ")";
    throw std::invalid_argument(text.str());
  }
  if (!(std::isfinite(lift_height_m) && lift_height_m >= 0.0 &&
        grasp_height_m + lift_height_m <= approach_height_m)) {
    std::ostringstream text;
    text << "executor parameter lift_height_m is " << lift_height_m
         << ", expected >= 0 and grasp_height_m + lift_height_m <= approach_height_m";
    throw std::invalid_argument(text.str());
  }
  requireFinitePositive(control_rate_hz, "control_rate_hz");
  limits.validate();
  requireFraction(descend_speed_fraction, "descend_speed_fraction");
  requireFraction(carry_speed_fraction, "carry_speed_fraction");
  if (max_retimes < 0) {
    throw std::invalid_argument("executor parameter max_retimes is " + std::to_string(max_retimes) +
                                ", expected >= 0");
  }
}

ActionExecutor::ActionExecutor(const panda_model::PandaKinematics& kinematics,
                               ExecutorParams params)
    : kinematics_(kinematics), params_(std::move(params)) {
  params_.validate();
}

double ActionExecutor::tcpYaw(const JointVector& q) const {
  const Eigen::Matrix3d r = kinematics_.tcpPoseInTable(q).linear();
  return std::atan2(r(1, 0), r(0, 0));
}

bool ActionExecutor::reachable(const Eigen::Vector2d& point_m) const {
  constexpr double kCellM = 0.01;
  if (!point_m.allFinite() || point_m.cwiseAbs().maxCoeff() > 100.0) return false;
  const auto ix = static_cast<std::int64_t>(std::floor(point_m.x() / kCellM));
  const auto iy = static_cast<std::int64_t>(std::floor(point_m.y() / kCellM));
  const std::int64_t key = (ix + (1 << 20)) * (std::int64_t{1} << 21) + (iy + (1 << 20));
  if (const auto found = reachable_cells_.find(key); found != reachable_cells_.end())
    return found->second;
  const Eigen::Vector2d centre((ix + 0.5) * kCellM, (iy + 0.5) * kCellM);
  bool ok = true;
  try {
    for (const double z : {params_.grasp_height_m, params_.approach_height_m}) {
      kinematics_.inverseTopDownInTable(Eigen::Vector3d(centre.x(), centre.y(), z), 0.0);
    }
  } catch (const panda_model::UnreachableError&) {
    ok = false;
  }
  reachable_cells_.emplace(key, ok);
  return ok;
}

ExecutionStep ActionExecutor::move(const std::string& name, const std::vector<Waypoint>& waypoints,
                                   const CartesianLimits& limits, const JointVector& q) const {
  const JointVector vmax = panda_model::PandaLimits::velocityMax();
  const double period = 1.0 / params_.control_rate_hz;
  CartesianLimits current = limits;
  double worst_ratio = 0.0;
  for (int attempt = 0; attempt <= params_.max_retimes; ++attempt) {
    ExecutionStep step;
    step.kind = ExecutionStep::Kind::kMove;
    step.name = name;
    try {
      step.cartesian = sampleMotion(waypoints, current, period);
    } catch (const MotionError& error) {
      throw ExecutionError(name + ": Ruckig cannot plan the motion (result code " +
                               std::to_string(error.code) + "): " + error.what(),
                           ExecutionError::Cause::kMotion, error.code);
    }
    // Joint angles along the motion, each IK seeded by the previous sample (continuity).
    std::vector<JointVector> qs{q};
    for (std::size_t s = 1; s < step.cartesian.size(); ++s) {
      const CartesianSample& sample = step.cartesian[s];
      try {
        qs.push_back(
            kinematics_.inverseTopDownInTable(sample.position_m, sample.yaw_rad, qs.back()));
      } catch (const panda_model::UnreachableError& error) {
        std::ostringstream text;
        text << name << " at t = " << sample.time_s << " s: " << error.what();
        throw ExecutionError(text.str(), ExecutionError::Cause::kInverseKinematics);
      }
      const double jump = (qs.back() - qs[qs.size() - 2]).cwiseAbs().maxCoeff();
      if (jump > kMaxJointStepRad) {
        std::ostringstream text;
        text << name << " at t = " << sample.time_s << " s: the inverse kinematics jumps by "
             << jump << " rad between two samples (another solution branch), limit "
             << kMaxJointStepRad;
        throw ExecutionError(text.str(), ExecutionError::Cause::kInverseKinematics);
      }
    }
    // Velocities: central differences inside, zero at the ends (the motion starts and ends at
    // rest).
    std::vector<panda_model::TrajectoryPoint> points(qs.size());
    worst_ratio = 0.0;
    for (std::size_t s = 0; s < qs.size(); ++s) {
      points[s].positions = qs[s];
      points[s].time_from_start_s = step.cartesian[s].time_s;
      JointVector v = JointVector::Zero();
      if (s > 0 && s + 1 < qs.size()) {
        v = (qs[s + 1] - qs[s - 1]) / (step.cartesian[s + 1].time_s - step.cartesian[s - 1].time_s);
      }
      if (s > 0) {
        const JointVector implied =
            (qs[s] - qs[s - 1]) / (step.cartesian[s].time_s - step.cartesian[s - 1].time_s);
        worst_ratio = std::max(worst_ratio, implied.cwiseAbs().cwiseQuotient(vmax).maxCoeff());
      }
      worst_ratio = std::max(worst_ratio, v.cwiseAbs().cwiseQuotient(vmax).maxCoeff());
      points[s].velocities.assign(v.data(), v.data() + kPandaJoints);
    }
    if (worst_ratio > 1.0) {
      // Slow the whole motion and plan it again. Scaling every limit by f scales the peak speed
      // of a velocity-limited motion by f, but that of a short, jerk-limited one only by about
      // f^(1/3): first by the overshoot (with a margin), then, if that was not enough, by its
      // square.
      const double f = 0.95 / worst_ratio;
      current = current.scaled(std::min(1.0, attempt == 0 ? f : f * f));
      continue;
    }
    step.trajectory = panda_model::JointTrajectory(std::move(points));
    const panda_model::TrajectoryCheck check = step.trajectory.check(q);
    if (!check.ok()) {
      throw ExecutionError(name + ": the joint trajectory fails its check: " + check.message,
                           ExecutionError::Cause::kTrajectoryCheck, static_cast<int>(check.error));
    }
    return step;
  }
  std::ostringstream text;
  text << name << ": joint velocities stay " << worst_ratio << " times Franka's limits after "
       << params_.max_retimes << " slower replans";
  throw ExecutionError(text.str(), ExecutionError::Cause::kTrajectoryCheck,
                       static_cast<int>(panda_model::TrajectoryError::kVelocityLimit));
}

ExecutionPlan ActionExecutor::plan(const Eigen::Vector2d& grasp_point_m,
                                   const Eigen::Vector2d& displacement_m, double yaw_rad,
                                   const JointVector& q_start) const {
  if (!grasp_point_m.allFinite() || !displacement_m.allFinite() || !std::isfinite(yaw_rad)) {
    std::ostringstream text;
    text << "action is not finite: grasp point (" << grasp_point_m.transpose()
         << ") m, displacement (" << displacement_m.transpose() << ") m, yaw " << yaw_rad << " rad";
    throw ExecutionError(text.str(), ExecutionError::Cause::kInput);
  }
  if (!q_start.allFinite()) {
    throw ExecutionError("joint state is not finite", ExecutionError::Cause::kInput);
  }
  try {
    return planWithYaws(grasp_point_m, displacement_m, yaw_rad, q_start);
  } catch (const ExecutionError& error) {
    const bool turn_problem = error.cause == ExecutionError::Cause::kInverseKinematics ||
                              error.cause == ExecutionError::Cause::kTrajectoryCheck;
    const panda_model::JointVector ready = panda_model::PandaLimits::ready();
    if (!turn_problem || (q_start - ready).cwiseAbs().maxCoeff() < 1e-3) throw;
    std::vector<ExecutionStep> first;
    ExecutionPlan plan;
    try {
      first = upAndUnwind(q_start);
      plan = planWithYaws(grasp_point_m, displacement_m, yaw_rad, ready);
    } catch (const ExecutionError& after) {
      throw ExecutionError(
          std::string(error.what()) + "; after unwinding to the ready pose: " + after.what(),
          after.cause, after.code);
    }
    for (auto step = first.rbegin(); step != first.rend(); ++step) {
      plan.duration_s += step->trajectory.duration();
      plan.steps.insert(plan.steps.begin(), std::move(*step));
    }
    return plan;
  }
}

std::optional<ExecutionStep> ActionExecutor::retreat(const JointVector& q) const {
  const Eigen::Vector3d tcp = kinematics_.tcpPoseInTable(q).translation();
  const double up_z = params_.approach_height_m;
  if (tcp.z() >= up_z - 1e-3) return std::nullopt;
  const double yaw = tcpYaw(q);
  return move("retreat", {{tcp, yaw}, {Eigen::Vector3d(tcp.x(), tcp.y(), up_z), yaw}},
              params_.limits.scaled(params_.descend_speed_fraction), q);
}

std::vector<ExecutionStep> ActionExecutor::upAndUnwind(const JointVector& q) const {
  std::vector<ExecutionStep> steps;
  JointVector at = q;
  if (std::optional<ExecutionStep> up = retreat(q)) {
    at = up->trajectory.points().back().positions;
    steps.push_back(std::move(*up));
  }
  steps.push_back(unwind(at));
  return steps;
}

Waypoint ActionExecutor::restFrom(double yaw) const {
  // The ready pose's yaw turned by the whole turns that bring it nearest `yaw`: the hand turns
  // back by at most half a turn, not on around.
  const JointVector ready = panda_model::PandaLimits::ready();
  const double ready_yaw = tcpYaw(ready);
  return {kinematics_.tcpPoseInTable(ready).translation(),
          ready_yaw + 2.0 * M_PI * std::round((yaw - ready_yaw) / (2.0 * M_PI))};
}

ExecutionPlan ActionExecutor::clearOut(const JointVector& q) const {
  if (!q.allFinite())
    throw ExecutionError("joint state is not finite", ExecutionError::Cause::kInput);
  const double yaw = tcpYaw(q);
  ExecutionPlan result;
  JointVector at = q;
  const auto add = [&](ExecutionStep step) {
    if (step.trajectory.duration() <= 0.0) return;
    at = step.trajectory.points().back().positions;
    result.duration_s += step.trajectory.duration();
    result.steps.push_back(std::move(step));
  };
  if (std::optional<ExecutionStep> up = retreat(q)) add(std::move(*up));
  const Waypoint from{kinematics_.tcpPoseInTable(at).translation(), yaw};
  try {
    add(move("clear", {from, restFrom(yaw)}, params_.limits, at));
  } catch (const ExecutionError& error) {
    if (error.cause == ExecutionError::Cause::kMotion) throw;
    add(unwind(at));  // throws in turn when the arm is too low for a joint-space move
  }
  result.final_q = at;
  return result;
}

ExecutionStep ActionExecutor::unwind(const JointVector& q) const {
  const JointVector target = panda_model::PandaLimits::ready();
  const JointVector delta = target - q;
  const JointVector vmax = panda_model::PandaLimits::velocityMax();
  constexpr double kVelocityFraction = 0.3, kMinDurationS = 1.0;
  // A quintic s(tau) peaks at 15/8 of the mean speed.
  double duration = kMinDurationS;
  for (int j = 0; j < panda_model::kPandaJoints; ++j)
    duration = std::max(duration, 15.0 / 8.0 * std::abs(delta[j]) / (kVelocityFraction * vmax[j]));
  const double period = 1.0 / params_.control_rate_hz;
  const int samples = static_cast<int>(std::ceil(duration / period));
  std::vector<panda_model::TrajectoryPoint> points(samples + 1);
  ExecutionStep step;
  step.kind = ExecutionStep::Kind::kMove;
  step.name = "unwind";
  for (int i = 0; i <= samples; ++i) {
    const double tau = static_cast<double>(i) / samples;
    const double s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    const double ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / duration;
    points[i].positions = q + s * delta;
    const JointVector v = ds * delta;
    points[i].velocities.assign(v.data(), v.data() + panda_model::kPandaJoints);
    points[i].time_from_start_s = tau * duration;
    const Eigen::Isometry3d tcp = kinematics_.tcpPoseInTable(points[i].positions);
    if (tcp.translation().z() < params_.approach_height_m - 1e-3) {
      std::ostringstream text;
      text << "unwind: the TCP would come down to " << tcp.translation().z()
           << " m on the way to the ready pose";
      throw ExecutionError(text.str(), ExecutionError::Cause::kInverseKinematics);
    }
    CartesianSample sample;
    sample.time_s = points[i].time_from_start_s;
    sample.position_m = tcp.translation();
    sample.yaw_rad = tcpYaw(points[i].positions);
    step.cartesian.push_back(sample);
  }
  // The TCP's speed and yaw rate along the joint-space path, by central differences.
  for (std::size_t i = 1; i + 1 < step.cartesian.size(); ++i) {
    const CartesianSample &before = step.cartesian[i - 1], &after = step.cartesian[i + 1];
    const double dt = after.time_s - before.time_s;
    step.cartesian[i].velocity_mps = (after.position_m - before.position_m) / dt;
    step.cartesian[i].yaw_rate_radps =
        std::remainder(after.yaw_rad - before.yaw_rad, 2.0 * M_PI) / dt;
  }
  step.trajectory = panda_model::JointTrajectory(std::move(points));
  const panda_model::TrajectoryCheck check = step.trajectory.check(q);
  if (!check.ok()) {
    throw ExecutionError("unwind: the joint trajectory fails its check: " + check.message,
                         ExecutionError::Cause::kTrajectoryCheck, static_cast<int>(check.error));
  }
  return step;
}

ExecutionPlan ActionExecutor::planWithYaws(const Eigen::Vector2d& grasp_point_m,
                                           const Eigen::Vector2d& displacement_m, double yaw_rad,
                                           const JointVector& q_start) const {
  // A parallel gripper grasps the same with yaw + pi: the turn nearest the current yaw first,
  // then the two others (joint 7 may reach its limit on the way to the first: the inverse
  // kinematics fails, or, held at the limit, it leaves the path faster than the joints may move).
  const double nearest = nearestGripperYaw(yaw_rad, tcpYaw(q_start));
  std::string reasons;
  int last_code = 0;
  for (const double yaw : {nearest, nearest + M_PI, nearest - M_PI}) {
    try {
      return planWithYaw(grasp_point_m, displacement_m, yaw, q_start);
    } catch (const ExecutionError& error) {
      const bool other_yaw_may_do = error.cause == ExecutionError::Cause::kInverseKinematics ||
                                    error.cause == ExecutionError::Cause::kTrajectoryCheck;
      if (!other_yaw_may_do) throw;
      if (error.cause == ExecutionError::Cause::kTrajectoryCheck) last_code = error.code;
      if (!reasons.empty()) reasons += "; ";
      std::ostringstream text;
      text << "with yaw " << yaw << " rad: " << error.what();
      reasons += text.str();
    }
  }
  if (last_code != 0)
    throw ExecutionError(reasons, ExecutionError::Cause::kTrajectoryCheck, last_code);
  throw ExecutionError(reasons, ExecutionError::Cause::kInverseKinematics);
}

ExecutionPlan ActionExecutor::planWithYaw(const Eigen::Vector2d& grasp_point_m,
                                          const Eigen::Vector2d& displacement_m, double yaw,
                                          const JointVector& q_start) const {
  const Waypoint start{kinematics_.tcpPoseInTable(q_start).translation(), tcpYaw(q_start)};
  const Eigen::Vector2d target = grasp_point_m + displacement_m;
  const auto at = [yaw](const Eigen::Vector2d& xy, double z) {
    return Waypoint{Eigen::Vector3d(xy.x(), xy.y(), z), yaw};
  };
  const double grasp_z = params_.grasp_height_m, up_z = params_.approach_height_m;
  const double carry_z = grasp_z + params_.lift_height_m;
  const CartesianLimits slow = params_.limits.scaled(params_.descend_speed_fraction);
  const CartesianLimits carry = params_.limits.scaled(params_.carry_speed_fraction);

  ExecutionPlan result;
  JointVector q = q_start;
  const auto add_move = [&](const std::string& name, const std::vector<Waypoint>& waypoints,
                            const CartesianLimits& limits) {
    ExecutionStep step = move(name, waypoints, limits, q);
    if (step.trajectory.duration() <= 0.0) return;  // already there
    q = step.trajectory.points().back().positions;
    result.duration_s += step.trajectory.duration();
    result.steps.push_back(std::move(step));
  };
  const auto add_gripper = [&](ExecutionStep::Kind kind, const std::string& name) {
    ExecutionStep step;
    step.kind = kind;
    step.name = name;
    result.steps.push_back(std::move(step));
  };
  // From below approach height (after a failed grasp, say), straight up first: never sweep
  // across the table at rope height.
  std::vector<Waypoint> approach{start};
  if (start.position_m.z() < up_z - 1e-3) {
    approach.push_back(
        {Eigen::Vector3d(start.position_m.x(), start.position_m.y(), up_z), start.yaw_rad});
  }
  approach.push_back(at(grasp_point_m, up_z));
  add_move("approach", approach, params_.limits);
  add_move("descend", {at(grasp_point_m, up_z), at(grasp_point_m, grasp_z)}, slow);
  add_gripper(ExecutionStep::Kind::kGrasp, "grasp");
  add_move("carry",
           {at(grasp_point_m, grasp_z), at(grasp_point_m, carry_z), at(target, carry_z),
            at(target, grasp_z)},
           carry);
  add_gripper(ExecutionStep::Kind::kRelease, "release");
  add_move("retreat", {at(target, grasp_z), at(target, up_z)}, slow);
  if (params_.return_to_rest) {
    // Back to the ready pose's position and yaw: each action then starts from the same turn of
    // the hand, and the next one turns it by at most a quarter turn (the nearest of yaw + k pi),
    // so joint 7 never creeps to its limit over many actions.
    add_move("clear", {at(target, up_z), restFrom(yaw)}, params_.limits);
  }
  result.final_q = q;
  return result;
}

void ExecutedPath::record(const ExecutionStep& step, double started_s, double finished_s) {
  if (done_) return;
  if (std::isnan(origin_s_)) {
    if (step.name != "descend") return;
    origin_s_ = started_s;
  }
  const double start = std::max(started_s - origin_s_, end());
  switch (step.kind) {
    case ExecutionStep::Kind::kMove:
      for (const CartesianSample& sample : step.cartesian) {
        const double t = start + sample.time_s;
        if (!time_s_.empty() && t <= time_s_.back()) continue;  // the previous move's end point
        time_s_.push_back(t);
        tcp_m_.push_back(sample.position_m);
      }
      if (step.name == "retreat") done_ = true;
      break;
    case ExecutionStep::Kind::kGrasp:
      grasp_time_s_ = std::max(finished_s - origin_s_, end());
      break;
    case ExecutionStep::Kind::kRelease:
      release_time_s_ = std::max({finished_s - origin_s_, end(), grasp_time_s_});
      break;
  }
}

bool ExecutedPath::complete() const {
  return !std::isnan(origin_s_) && time_s_.size() >= 2 && grasp_time_s_ >= 0.0 &&
         release_time_s_ >= grasp_time_s_;
}

}  // namespace rope_mpc
