#include "panda_model/panda_kinematics.h"

#include <cmath>
#include <sstream>

#include <Eigen/Dense>

namespace panda_model {
namespace {

// Franka's modified DH table (a, d, alpha per joint, then the flange), metres and radians.
struct DhRow {
  double a, d, alpha;
};
constexpr DhRow kDh[kPandaJoints + 1] = {
    {0.0, 0.333, 0.0},       {0.0, 0.0, -M_PI / 2},       {0.0, 0.316, M_PI / 2},
    {0.0825, 0.0, M_PI / 2}, {-0.0825, 0.384, -M_PI / 2}, {0.0, 0.0, M_PI / 2},
    {0.088, 0.0, M_PI / 2},  {0.0, 0.107, 0.0},
};

// Craig's convention: RotX(alpha) TransX(a) RotZ(theta) TransZ(d).
Eigen::Isometry3d dhTransform(const DhRow& row, double theta) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.rotate(Eigen::AngleAxisd(row.alpha, Eigen::Vector3d::UnitX()));
  t.translate(Eigen::Vector3d(row.a, 0, 0));
  t.rotate(Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()));
  t.translate(Eigen::Vector3d(0, 0, row.d));
  return t;
}

constexpr double kPositionTolM = 1e-5;
constexpr double kRotationTolRad = 1e-4;
constexpr int kMaxIterations = 300;

}  // namespace

JointVector PandaLimits::positionMin() {
  return (JointVector() << -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
      .finished();
}
JointVector PandaLimits::positionMax() {
  return (JointVector() << 2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973).finished();
}
JointVector PandaLimits::velocityMax() {
  return (JointVector() << 2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100).finished();
}
JointVector PandaLimits::ready() {
  return (JointVector() << 0, -M_PI / 4, 0, -3 * M_PI / 4, 0, M_PI / 2, M_PI / 4).finished();
}

PandaKinematics::PandaKinematics(const Eigen::Isometry3d& base_in_table)
    : base_in_table_(base_in_table) {}

std::array<Eigen::Isometry3d, kPandaJoints + 1> PandaKinematics::linkPoses(
    const JointVector& q) const {
  std::array<Eigen::Isometry3d, kPandaJoints + 1> poses;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int i = 0; i <= kPandaJoints; ++i) {
    t = t * dhTransform(kDh[i], i < kPandaJoints ? q[i] : 0.0);
    poses[i] = t;
  }
  return poses;
}

Eigen::Isometry3d PandaKinematics::handPose(const JointVector& q) const {
  return linkPoses(q)[kPandaJoints] * Eigen::AngleAxisd(-M_PI / 4, Eigen::Vector3d::UnitZ());
}

Eigen::Isometry3d PandaKinematics::tcpPose(const JointVector& q) const {
  return handPose(q) * Eigen::Translation3d(0, 0, kTcpOffsetM);
}

Eigen::Isometry3d PandaKinematics::tcpPoseInTable(const JointVector& q) const {
  return base_in_table_ * tcpPose(q);
}

Eigen::Matrix3d PandaKinematics::topDownRotation(double yaw_rad) {
  return (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

std::optional<std::string> PandaKinematics::positionLimitViolation(const JointVector& q) {
  const JointVector low = PandaLimits::positionMin(), high = PandaLimits::positionMax();
  for (int i = 0; i < kPandaJoints; ++i) {
    if (!(q[i] >= low[i] && q[i] <= high[i])) {
      std::ostringstream text;
      text << "panda_joint" << i + 1 << " is " << q[i] << " rad, limits " << low[i] << " to "
           << high[i];
      return text.str();
    }
  }
  return std::nullopt;
}

std::optional<JointVector> PandaKinematics::solve(const Eigen::Isometry3d& target,
                                                  const JointVector& seed, double* residual) const {
  const JointVector low = PandaLimits::positionMin(), high = PandaLimits::positionMax();
  const JointVector middle = (low + high) / 2;
  JointVector q = seed.cwiseMax(low).cwiseMin(high);
  constexpr double kDamping = 1e-4;
  for (int iteration = 0; iteration < kMaxIterations; ++iteration) {
    const auto poses = linkPoses(q);
    const Eigen::Isometry3d tcp = tcpPose(q);
    Eigen::Matrix<double, 6, 1> error;
    error.head<3>() = target.translation() - tcp.translation();
    const Eigen::AngleAxisd rotation(target.linear() * tcp.linear().transpose());
    error.tail<3>() = rotation.angle() * rotation.axis();
    *residual = error.head<3>().norm() + error.tail<3>().norm();
    if (error.head<3>().norm() < kPositionTolM && error.tail<3>().norm() < kRotationTolRad)
      return q;
    // Geometric Jacobian of the TCP: joint i turns about z of frame i (modified DH).
    Eigen::Matrix<double, 6, kPandaJoints> jacobian;
    for (int i = 0; i < kPandaJoints; ++i) {
      const Eigen::Vector3d axis = poses[i].linear().col(2);
      jacobian.col(i).head<3>() = axis.cross(tcp.translation() - poses[i].translation());
      jacobian.col(i).tail<3>() = axis;
    }
    const Eigen::Matrix<double, 6, 6> jjt =
        jacobian * jacobian.transpose() + kDamping * Eigen::Matrix<double, 6, 6>::Identity();
    const Eigen::Matrix<double, kPandaJoints, 6> pseudo_inverse =
        jacobian.transpose() * jjt.inverse();
    // Null-space motion toward the middle of the joint ranges keeps away from the limits; it
    // stops near the target, where it would only slow the last digits down.
    const double null_gain = *residual > 1e-3 ? 0.02 : 0.0;
    const JointVector null_space = (Eigen::Matrix<double, kPandaJoints, kPandaJoints>::Identity() -
                                    pseudo_inverse * jacobian) *
                                   (null_gain * (middle - q));
    JointVector step = pseudo_inverse * error + null_space;
    const double largest = step.cwiseAbs().maxCoeff();
    if (largest > 0.2) step *= 0.2 / largest;  // radians per iteration
    q = (q + step).cwiseMax(low).cwiseMin(high);
  }
  return std::nullopt;
}

JointVector PandaKinematics::inverseTopDown(const Eigen::Vector3d& tcp_m, double yaw_rad,
                                            const JointVector& seed) const {
  if (!tcp_m.allFinite() || !std::isfinite(yaw_rad))
    throw UnreachableError("top-down pose is not finite");
  std::optional<JointVector> best;
  double best_residual = INFINITY;
  for (const double yaw : {yaw_rad, yaw_rad + M_PI}) {
    Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
    target.linear() = topDownRotation(yaw);
    target.translation() = tcp_m;
    double residual = INFINITY;
    const auto q = solve(target, seed, &residual);
    if (q && (!best || (*q - seed).norm() < (*best - seed).norm())) best = q;
    best_residual = std::min(best_residual, residual);
  }
  if (!best) {
    std::ostringstream text;
    text << "no joint angles within the limits put the TCP at (" << tcp_m.x() << ", " << tcp_m.y()
         << ", " << tcp_m.z() << ") m in panda_link0 pointing down with yaw " << yaw_rad
         << " rad (closest: " << best_residual << " m + rad off)";
    throw UnreachableError(text.str());
  }
  return *best;
}

JointVector PandaKinematics::inverseTopDownInTable(const Eigen::Vector3d& tcp_m, double yaw_rad,
                                                   const JointVector& seed) const {
  const Eigen::Vector3d in_base = base_in_table_.inverse() * tcp_m;
  const double base_yaw = std::atan2(base_in_table_.linear()(1, 0), base_in_table_.linear()(0, 0));
  return inverseTopDown(in_base, yaw_rad - base_yaw, seed);
}

}  // namespace panda_model
