// The rope's own mechanics, which Bullet's soft body does not have: a bending energy on the angles
// between neighbouring segments (discrete elastic rods) and Coulomb friction against the table.
// Eigen only; RopeWorld applies them to its soft-body nodes at every Bullet step.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace panda_bullet_sim {

/// Node positions or per-node vectors, one row per node, metres (or N, m/s).
using NodeMatrix = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Bending energy of a chain of nodes, joules: at each interior node i,
///   E_i = EI / (2 l) |kb_i|^2,  |kb_i| = 2 tan(phi_i / 2),
/// the discrete elastic rods' curvature binormal (Bergou et al. 2008) of an isotropic rope whose
/// rest shape is straight; phi_i is the turning angle between segments i-1 and i, `segment_m` (l)
/// the segments' rest length, `ei` the bending stiffness in N m^2. For small angles this is the
/// continuum energy EI kappa^2 / 2 per length with kappa = phi / l.
double bendingEnergy(const NodeMatrix& x, double ei, double segment_m);

/// The forces of that energy on the nodes (its negative gradient), N. Turning angles beyond
/// kMaxForceAngleRad (a fold the rope's own thickness prevents) are pushed back as hard as at that
/// angle, not harder: the energy's gradient grows without bound towards a full fold.
NodeMatrix bendingForces(const NodeMatrix& x, double ei, double segment_m);
constexpr double kMaxForceAngleRad = 2.4;  // about 138 degrees

/// Turning angle at each interior node, radians (n - 2 values, 0 for a straight rope).
Eigen::VectorXd turningAngles(const NodeMatrix& x);

/// One time step of the bending forces, linearly implicit: the velocity change dv solves
///   (M + h^2 K) dv = h (F(x) - h K v),
/// with K = D^T diag(k_i) D, D the second difference (1, -2, 1) at each hinge i and
/// k_i = EI / l^3 s(phi_i) the hinge's stiffness along its angle: s = 1 for a straight hinge,
/// growing with the angle as the energy's second derivative does (8 at 90 degrees). The same K
/// acts on x, y and z; the pentadiagonal system is factored anew at each step. Explicit steps
/// would need h below about 0.5 sqrt(m l^3 / EI) (under a millisecond for the default rope);
/// this one is stable far beyond, and F(x) is the exact angle-based force, so the rope comes to
/// rest where the energy says.
class BendingStep {
 public:
  /// `node_mass_kg`: each node's mass. Throws std::invalid_argument for fewer than 3 nodes, a
  /// non-positive mass, segment or step, or a negative EI.
  BendingStep(const Eigen::VectorXd& node_mass_kg, double ei, double segment_m, double step_s);
  /// dv (m/s) for positions x and velocities v (num_nodes x 3). Nodes marked in `held` (an
  /// anchor holds them: the gripper, a clamp) do not move with the bending forces and hold their
  /// neighbours as a clamp would; their dv is 0.
  NodeMatrix velocityChange(const NodeMatrix& x, const NodeMatrix& v,
                            const std::vector<bool>& held = {}) const;
  /// The same on raw row-major num_nodes x 3 arrays (RopeWorld's per-step call, no allocation);
  /// `dv` must not alias `x` or `v`. Not thread-safe: it reuses buffers of its own.
  void velocityChange(const double* x, const double* v, const std::vector<bool>& held,
                      double* dv) const;

 private:
  int n_;
  Eigen::VectorXd mass_;
  double ei_;
  double segment_m_;
  double step_s_;
  // Work buffers of velocityChange: K's bands, the factor's bands and diagonal.
  mutable std::vector<double> k0_, k1_, k2_, l1_, l2_, diag_, inv_diag_;
};

/// Lumped node masses of a uniform rope, kg: each node carries the rope within half a segment of
/// it (the ends half as much as the others), `linear_density` (kg/m) times `length_m` in all.
Eigen::VectorXd lumpedNodeMasses(int num_nodes, double linear_density, double length_m);

/// Coulomb friction on one node sliding on the table: its planar velocity after a step, given the
/// planar velocity it would have without friction (m/s), the friction coefficient, the normal
/// force per unit mass (m/s^2, >= 0) and the step (s). A node whose planar speed is below what
/// friction removes in one step stops (sticks); a faster one slows by that amount.
Eigen::Vector2d coulombFriction(const Eigen::Vector2d& planar_velocity, double mu,
                                double normal_per_kg, double step_s);

}  // namespace panda_bullet_sim
