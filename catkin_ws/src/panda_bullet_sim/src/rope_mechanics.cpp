#include "panda_bullet_sim/rope_mechanics.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace panda_bullet_sim {
namespace {

// 1 + cos(phi) at kMaxForceAngleRad: below it the force stops growing.
const double kMinOnePlusCos = 1.0 + std::cos(kMaxForceAngleRad);
// A held node's mass in the implicit solve, relative to its own: large enough that its velocity
// change is nil, small enough for the factorisation to stay well conditioned.
constexpr double kHeldMassFactor = 1e9;

// |kb|^2 = 4 (1 - c) / (1 + c) with c = cos(phi): the DER curvature's square as a function of c.
double curvatureSquared(double c) { return 4.0 * (1.0 - c) / (1.0 + c); }

}  // namespace

double bendingEnergy(const NodeMatrix& x, double ei, double segment_m) {
  double energy = 0.0;
  for (int i = 1; i + 1 < x.rows(); ++i) {
    const Eigen::Vector3d a = x.row(i) - x.row(i - 1), b = x.row(i + 1) - x.row(i);
    const double la = a.norm(), lb = b.norm();
    if (la <= 0.0 || lb <= 0.0) continue;
    energy += ei / (2.0 * segment_m) * curvatureSquared(a.dot(b) / (la * lb));
  }
  return energy;
}

NodeMatrix bendingForces(const NodeMatrix& x, double ei, double segment_m) {
  NodeMatrix f = NodeMatrix::Zero(x.rows(), 3);
  const double scale = ei / (2.0 * segment_m);
  for (int i = 1; i + 1 < x.rows(); ++i) {
    const Eigen::Vector3d a = x.row(i) - x.row(i - 1), b = x.row(i + 1) - x.row(i);
    const double la = a.norm(), lb = b.norm();
    if (la <= 1e-12 || lb <= 1e-12) continue;
    const Eigen::Vector3d ua = a / la, ub = b / lb;
    const double c = ua.dot(ub);
    // d|kb|^2/dc = -8 / (1 + c)^2, held at its value for kMaxForceAngleRad beyond it.
    const double one_plus = std::max(1.0 + c, kMinOnePlusCos);
    const double de_dc = scale * -8.0 / (one_plus * one_plus);
    const Eigen::Vector3d grad_a = de_dc * (ub - c * ua) / la;  // dE/da
    const Eigen::Vector3d grad_b = de_dc * (ua - c * ub) / lb;  // dE/db
    // a = x_i - x_{i-1}, b = x_{i+1} - x_i; the force is minus the gradient.
    f.row(i - 1) += grad_a;
    f.row(i) -= grad_a - grad_b;
    f.row(i + 1) -= grad_b;
  }
  return f;
}

Eigen::VectorXd turningAngles(const NodeMatrix& x) {
  Eigen::VectorXd angles = Eigen::VectorXd::Zero(std::max<Eigen::Index>(x.rows() - 2, 0));
  for (int i = 1; i + 1 < x.rows(); ++i) {
    const Eigen::Vector3d a = x.row(i) - x.row(i - 1), b = x.row(i + 1) - x.row(i);
    const double la = a.norm(), lb = b.norm();
    if (la <= 0.0 || lb <= 0.0) continue;
    angles(i - 1) = std::acos(std::clamp(a.dot(b) / (la * lb), -1.0, 1.0));
  }
  return angles;
}

Eigen::VectorXd lumpedNodeMasses(int num_nodes, double linear_density, double length_m) {
  const double segment_mass = linear_density * length_m / (num_nodes - 1);
  Eigen::VectorXd masses = Eigen::VectorXd::Constant(num_nodes, segment_mass);
  masses(0) = masses(num_nodes - 1) = segment_mass / 2.0;
  return masses;
}

BendingStep::BendingStep(const Eigen::VectorXd& node_mass_kg, double ei, double segment_m,
                         double step_s)
    : n_(static_cast<int>(node_mass_kg.size())),
      mass_(node_mass_kg),
      ei_(ei),
      segment_m_(segment_m),
      step_s_(step_s) {
  if (n_ < 3)
    throw std::invalid_argument("bending needs at least 3 nodes, got " + std::to_string(n_));
  if (!(node_mass_kg.minCoeff() > 0.0) || !(segment_m > 0.0) || !(step_s > 0.0) || !(ei >= 0.0))
    throw std::invalid_argument("bending needs a positive node mass, segment and step, EI >= 0");
}

NodeMatrix BendingStep::velocityChange(const NodeMatrix& x, const NodeMatrix& v,
                                       const std::vector<bool>& held) const {
  NodeMatrix dv(n_, 3);
  velocityChange(x.data(), v.data(), held, dv.data());
  return dv;
}

void BendingStep::velocityChange(const double* x, const double* v, const std::vector<bool>& held,
                                 double* dv) const {
  const int n = n_;
  if (ei_ <= 0.0) {
    std::fill(dv, dv + 3 * n, 0.0);
    return;
  }
  // One pass over the hinges: the force (as bendingForces) and the hinge's stiffness along its
  // angle, d^2 |kb|^2 / d phi^2 / 2 = sec^4(phi/2) + 2 tan^2(phi/2) sec^2(phi/2) with
  // sec^2(phi/2) = 2 / (1 + cos phi), held at its value for kMaxForceAngleRad beyond it, as
  // the force is. K is symmetric pentadiagonal: its diagonal k0_ and off-diagonals k1_, k2_.
  const double stiffness = ei_ / (segment_m_ * segment_m_ * segment_m_);
  const double scale = ei_ / (2.0 * segment_m_);
  k0_.assign(n, 0.0);
  k1_.assign(n, 0.0);
  k2_.assign(n, 0.0);
  double* f = dv;  // the force, then the right-hand side, then the solution, in place
  std::fill(f, f + 3 * n, 0.0);
  for (int i = 1; i + 1 < n; ++i) {
    const double* p = x + 3 * (i - 1);
    const double a[3] = {p[3] - p[0], p[4] - p[1], p[5] - p[2]};
    const double b[3] = {p[6] - p[3], p[7] - p[4], p[8] - p[5]};
    const double la = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    const double lb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    if (la <= 1e-12 || lb <= 1e-12) continue;
    const double inv_la = 1.0 / la, inv_lb = 1.0 / lb;
    const double c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) * inv_la * inv_lb;
    const double inv_one_plus = 1.0 / std::max(1.0 + c, kMinOnePlusCos);
    const double de_dc = scale * -8.0 * inv_one_plus * inv_one_plus;
    const double g = de_dc * inv_la * inv_lb;
    const double ca = c * lb * inv_la, cb = c * la * inv_lb;
    for (int d = 0; d < 3; ++d) {
      // dE/da = de_dc (ub - c ua) / la, dE/db = de_dc (ua - c ub) / lb
      const double grad_a = g * (b[d] - ca * a[d]);
      const double grad_b = g * (a[d] - cb * b[d]);
      f[3 * (i - 1) + d] += grad_a;
      f[3 * i + d] += grad_b - grad_a;
      f[3 * (i + 1) + d] -= grad_b;
    }
    const double sec2 = 2.0 * inv_one_plus;
    const double k = stiffness * (sec2 * sec2 + 2.0 * (sec2 - 1.0) * sec2);
    k0_[i - 1] += k;  // (1, -2, 1) outer (1, -2, 1)
    k0_[i] += 4.0 * k;
    k0_[i + 1] += k;
    k1_[i - 1] -= 2.0 * k;  // (i-1, i)
    k1_[i] -= 2.0 * k;      // (i, i+1)
    k2_[i - 1] += k;        // (i-1, i+1)
  }
  // rhs = h (F - h K v); a held node is one of infinite mass: no velocity change, whatever
  // pushes on it.
  const double h = step_s_, h2 = step_s_ * step_s_;
  diag_.resize(n);
  for (int i = 0; i < n; ++i) {
    const bool is_held = i < static_cast<int>(held.size()) && held[i];
    diag_[i] = mass_(i) * (is_held ? kHeldMassFactor : 1.0) + h2 * k0_[i];
    for (int d = 0; d < 3; ++d) {
      if (is_held) {
        f[3 * i + d] = 0.0;
        continue;
      }
      double kv = k0_[i] * v[3 * i + d];
      if (i >= 1) kv += k1_[i - 1] * v[3 * (i - 1) + d];
      if (i + 1 < n) kv += k1_[i] * v[3 * (i + 1) + d];
      if (i >= 2) kv += k2_[i - 2] * v[3 * (i - 2) + d];
      if (i + 2 < n) kv += k2_[i] * v[3 * (i + 2) + d];
      f[3 * i + d] = h * (f[3 * i + d] - h * kv);
    }
  }
  // LDL^T of A = M + h^2 K (positive definite), then the solve, both O(n). l1_[i] = L(i, i-1),
  // l2_[i] = L(i, i-2); diag_ becomes D.
  l1_.assign(n, 0.0);
  l2_.assign(n, 0.0);
  inv_diag_.resize(n);
  for (int i = 0; i < n; ++i) {
    if (i >= 2) l2_[i] = h2 * k2_[i - 2] * inv_diag_[i - 2];
    if (i >= 1)
      l1_[i] = (h2 * k1_[i - 1] - (i >= 2 ? l2_[i] * diag_[i - 2] * l1_[i - 1] : 0.0)) *
               inv_diag_[i - 1];
    diag_[i] -= (i >= 1 ? l1_[i] * l1_[i] * diag_[i - 1] : 0.0) +
                (i >= 2 ? l2_[i] * l2_[i] * diag_[i - 2] : 0.0);
    inv_diag_[i] = 1.0 / diag_[i];
  }
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) {
      if (i >= 1) f[3 * i + d] -= l1_[i] * f[3 * (i - 1) + d];
      if (i >= 2) f[3 * i + d] -= l2_[i] * f[3 * (i - 2) + d];
    }
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) f[3 * i + d] *= inv_diag_[i];
  for (int i = n - 1; i >= 0; --i)
    for (int d = 0; d < 3; ++d) {
      if (i + 1 < n) f[3 * i + d] -= l1_[i + 1] * f[3 * (i + 1) + d];
      if (i + 2 < n) f[3 * i + d] -= l2_[i + 2] * f[3 * (i + 2) + d];
    }
}

Eigen::Vector2d coulombFriction(const Eigen::Vector2d& planar_velocity, double mu,
                                double normal_per_kg, double step_s) {
  const double removed = mu * std::max(normal_per_kg, 0.0) * step_s;  // m/s this step
  const double speed = planar_velocity.norm();
  if (speed <= removed) return Eigen::Vector2d::Zero();
  return planar_velocity * (1.0 - removed / speed);
}

}  // namespace panda_bullet_sim
