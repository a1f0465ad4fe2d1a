#include "panda_model/joint_trajectory.h"

#include <cmath>
#include <sstream>

namespace panda_model {
namespace {

constexpr double kVelocitySlack = 1.01;
constexpr double kStartToleranceRad = 1e-3;

TrajectoryCheck failure(TrajectoryError error, const std::string& message) {
  return {error, message};
}

}  // namespace

TrajectoryCheck JointTrajectory::check(const JointVector& start) const {
  if (points_.empty()) return failure(TrajectoryError::kInvalidJoints, "trajectory has no points");
  const JointVector vmax = PandaLimits::velocityMax();
  JointVector previous = start;
  double previous_t = 0.0;
  for (std::size_t p = 0; p < points_.size(); ++p) {
    const TrajectoryPoint& point = points_[p];
    std::ostringstream where;
    where << "point " << p;
    const double t = point.time_from_start_s;
    if (!std::isfinite(t) || t < 0.0 || (p > 0 && t <= previous_t)) {
      std::ostringstream text;
      text << where.str() << " time_from_start is " << t << " s, expected finite and after "
           << previous_t << " s";
      return failure(TrajectoryError::kInvalidTiming, text.str());
    }
    if (!point.positions.allFinite())
      return failure(TrajectoryError::kPositionLimit, where.str() + " has a non-finite position");
    if (const auto violation = PandaKinematics::positionLimitViolation(point.positions))
      return failure(TrajectoryError::kPositionLimit, where.str() + ": " + *violation);
    if (!point.velocities.empty() && point.velocities.size() != kPandaJoints) {
      std::ostringstream text;
      text << where.str() << " has " << point.velocities.size() << " velocities, expected 0 or 7";
      return failure(TrajectoryError::kInvalidJoints, text.str());
    }
    for (std::size_t j = 0; j < point.velocities.size(); ++j) {
      const double v = point.velocities[j];
      if (!(std::abs(v) <= vmax[static_cast<int>(j)] * kVelocitySlack)) {
        std::ostringstream text;
        text << where.str() << ": panda_joint" << j + 1 << " velocity is " << v << " rad/s, limit "
             << vmax[static_cast<int>(j)];
        return failure(TrajectoryError::kVelocityLimit, text.str());
      }
    }
    if (p == 0 && t == 0.0) {
      const double off = (point.positions - start).cwiseAbs().maxCoeff();
      if (off > kStartToleranceRad) {
        std::ostringstream text;
        text << "point 0 at time 0 is " << off << " rad from where the arm is";
        return failure(TrajectoryError::kStartMismatch, text.str());
      }
    } else {
      const double dt = t - previous_t;
      for (int j = 0; j < kPandaJoints; ++j) {
        const double v = std::abs(point.positions[j] - previous[j]) / dt;
        if (v > vmax[j] * kVelocitySlack) {
          std::ostringstream text;
          text << where.str() << ": reaching it needs panda_joint" << j + 1 << " at " << v
               << " rad/s, limit " << vmax[j];
          return failure(TrajectoryError::kVelocityLimit, text.str());
        }
      }
    }
    previous = point.positions;
    previous_t = t;
  }
  return {};
}

JointVector JointTrajectory::sample(const JointVector& start, double t_s) const {
  JointVector from = start;
  double from_t = 0.0;
  for (const TrajectoryPoint& point : points_) {
    if (t_s <= point.time_from_start_s) {
      const double span = point.time_from_start_s - from_t;
      const double s = span > 0.0 ? (t_s - from_t) / span : 1.0;
      return from + std::max(0.0, std::min(1.0, s)) * (point.positions - from);
    }
    from = point.positions;
    from_t = point.time_from_start_s;
  }
  return from;
}

}  // namespace panda_model
