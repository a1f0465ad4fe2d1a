#include "rope_mpc/cartesian_motion.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <ruckig/ruckig.hpp>

namespace rope_mpc {

struct CartesianSegment::Profile {
  ruckig::Trajectory<2> trajectory;
};

namespace {

void requirePositive(double value, const std::string& field) {
  if (!(std::isfinite(value) && value > 0.0)) {
    throw std::invalid_argument(field + " is " + std::to_string(value) + ", expected > 0");
  }
}

void requireFinite(const Waypoint& w, const std::string& name) {
  if (!w.position_m.allFinite() || !std::isfinite(w.yaw_rad)) {
    throw std::invalid_argument(
        name + " is not finite (position " + std::to_string(w.position_m.x()) + ", " +
        std::to_string(w.position_m.y()) + ", " + std::to_string(w.position_m.z()) + ", yaw " +
        std::to_string(w.yaw_rad) + ")");
  }
}

}  // namespace

CartesianLimits CartesianLimits::scaled(double fraction) const {
  if (!(fraction > 0.0 && fraction <= 1.0)) {
    throw std::invalid_argument("limit fraction is " + std::to_string(fraction) +
                                ", expected in (0, 1]");
  }
  CartesianLimits out = *this;
  out.max_velocity_mps *= fraction;
  out.max_acceleration_mps2 *= fraction;
  out.max_jerk_mps3 *= fraction;
  out.max_angular_velocity_radps *= fraction;
  out.max_angular_acceleration_radps2 *= fraction;
  out.max_angular_jerk_radps3 *= fraction;
  return out;
}

void CartesianLimits::validate() const {
  requirePositive(max_velocity_mps, "max_velocity_mps");
  requirePositive(max_acceleration_mps2, "max_acceleration_mps2");
  requirePositive(max_jerk_mps3, "max_jerk_mps3");
  requirePositive(max_angular_velocity_radps, "max_angular_velocity_radps");
  requirePositive(max_angular_acceleration_radps2, "max_angular_acceleration_radps2");
  requirePositive(max_angular_jerk_radps3, "max_angular_jerk_radps3");
}

CartesianSegment::CartesianSegment(const Waypoint& from, const Waypoint& to,
                                   const CartesianLimits& limits)
    : from_(from) {
  limits.validate();
  requireFinite(from, "from waypoint");
  requireFinite(to, "to waypoint");
  const Eigen::Vector3d along = to.position_m - from.position_m;
  length_m_ = along.norm();
  direction_ = length_m_ > 0.0 ? Eigen::Vector3d(along / length_m_) : Eigen::Vector3d::Zero();
  ruckig::InputParameter<2> input;
  input.current_position = {0.0, from.yaw_rad};
  input.current_velocity = {0.0, 0.0};
  input.current_acceleration = {0.0, 0.0};
  input.target_position = {length_m_, to.yaw_rad};
  input.target_velocity = {0.0, 0.0};
  input.target_acceleration = {0.0, 0.0};
  input.max_velocity = {limits.max_velocity_mps, limits.max_angular_velocity_radps};
  input.max_acceleration = {limits.max_acceleration_mps2, limits.max_angular_acceleration_radps2};
  input.max_jerk = {limits.max_jerk_mps3, limits.max_angular_jerk_radps3};
  input.synchronization = ruckig::Synchronization::Time;
  auto profile = std::make_shared<Profile>();
  ruckig::Ruckig<2> otg;
  const ruckig::Result result = otg.calculate(input, profile->trajectory);
  if (result < 0) {
    throw MotionError("Ruckig could not plan the segment (result code " +
                          std::to_string(static_cast<int>(result)) + ", " +
                          std::to_string(length_m_) + " m, yaw " + std::to_string(from.yaw_rad) +
                          " -> " + std::to_string(to.yaw_rad) + " rad)",
                      static_cast<int>(result));
  }
  duration_s_ = profile->trajectory.get_duration();
  profile_ = std::move(profile);
}

CartesianSample CartesianSegment::at(double t_s) const {
  const double t = std::clamp(t_s, 0.0, duration_s_);
  std::array<double, 2> p{}, v{}, a{};
  profile_->trajectory.at_time(t, p, v, a);
  CartesianSample s;
  s.time_s = t;
  s.position_m = from_.position_m + p[0] * direction_;
  s.velocity_mps = v[0] * direction_;
  s.acceleration_mps2 = a[0] * direction_;
  s.yaw_rad = p[1];
  s.yaw_rate_radps = v[1];
  return s;
}

std::vector<CartesianSample> sampleMotion(const std::vector<Waypoint>& waypoints,
                                          const CartesianLimits& limits, double period_s) {
  requirePositive(period_s, "period_s");
  if (waypoints.size() < 2) {
    throw std::invalid_argument("waypoints has " + std::to_string(waypoints.size()) +
                                " entries, expected at least 2");
  }
  std::vector<CartesianSample> samples;
  double start = 0.0;
  for (size_t w = 0; w + 1 < waypoints.size(); ++w) {
    const CartesianSegment segment(waypoints[w], waypoints[w + 1], limits);
    const int steps = static_cast<int>(std::ceil(segment.duration() / period_s - 1e-9));
    for (int k = (w == 0 ? 0 : 1); k <= steps; ++k) {
      CartesianSample s = segment.at(std::min(k * period_s, segment.duration()));
      s.time_s = start + std::min(k * period_s, segment.duration());
      samples.push_back(s);
    }
    start += segment.duration();
  }
  return samples;
}

}  // namespace rope_mpc
