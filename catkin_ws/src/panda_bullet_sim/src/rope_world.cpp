#include "panda_bullet_sim/rope_world.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include <BulletSoftBody/btSoftBodyRigidBodyCollisionConfiguration.h>
#include <BulletSoftBody/btSoftRigidDynamicsWorld.h>
#include <btBulletDynamicsCommon.h>

#include "bullet_eigen.h"

namespace panda_bullet_sim {
namespace {

constexpr double kGravity = 9.81;  // m/s^2
// Thick, so that the signed distance field Bullet samples around the table (on a coarse voxel
// grid) is the distance to the top face everywhere near it: with a thin table, the field inside it
// interpolates towards the bottom face and a node pressed slightly in falls through.
constexpr double kTableThickness = 1.0;   // m
constexpr double kSdfVoxelM = 0.05;       // m, voxel of that field
constexpr double kGripperRadius = 0.01;   // m, the gripper body (it collides with nothing)
constexpr int kStabilityCheckEvery = 10;  // steps
// Bullet's own coefficients, internal: the physical parameters are in RopeParams.
// Structural links as stiff as Bullet makes them (kLST), and the position-solver iterations that
// keep the rope's length within a percent or so under the gripper's pull.
constexpr double kLinkStiffness = 1.0;
constexpr int kSolverIterations = 4;
// Contacts with the static table use the "kinetic" hardness kKHR. Bullet's default 0.1 lets a
// node sink through the table's margin; 0.3 and more make the rope bounce on it and never settle.
constexpr double kContactHardness = 0.2;
// A node this close above its resting height (its radius over the table top) touches the table:
// Coulomb friction acts on it. Nodes rest up to a few millimetres inside the margin.
constexpr double kContactBandM = 0.001;

template <typename... Parts>
std::string join(const Parts&... parts) {
  std::ostringstream text;
  (text << ... << parts);
  return text.str();
}

}  // namespace

RopeWorld::RopeWorld(const RopeParams& params) : params_(params) {
  params_.validate();
  collision_config_ = std::make_unique<btSoftBodyRigidBodyCollisionConfiguration>();
  dispatcher_ = std::make_unique<btCollisionDispatcher>(collision_config_.get());
  broadphase_ = std::make_unique<btDbvtBroadphase>();
  solver_ = std::make_unique<btSequentialImpulseConstraintSolver>();
  world_ = std::make_unique<btSoftRigidDynamicsWorld>(dispatcher_.get(), broadphase_.get(),
                                                      solver_.get(), collision_config_.get());
  world_->setGravity(btVector3(0, 0, -kGravity));
  // The soft-body world info has a gravity of its own, which the rope uses.
  btSoftBodyWorldInfo& info = world_->getWorldInfo();
  info.m_gravity = btVector3(0, 0, -kGravity);
  info.air_density = 0;
  info.water_density = 0;
  info.m_sparsesdf.Initialize();
  info.m_sparsesdf.setDefaultVoxelsz(kSdfVoxelM);
  info.m_sparsesdf.Reset();

  // A box, not a btStaticPlaneShape: soft bodies collide with a plane unreliably.
  const double half = params_.table_size_m / 2.0;
  table_shape_ = std::make_unique<btBoxShape>(btVector3(half, half, kTableThickness / 2));
  table_shape_->setMargin(0.001);
  btTransform table_pose;
  table_pose.setIdentity();
  table_pose.setOrigin(btVector3(0, 0, -kTableThickness / 2));  // top surface at z = 0
  table_ = std::make_unique<btRigidBody>(
      btRigidBody::btRigidBodyConstructionInfo(0.0, nullptr, table_shape_.get()));
  table_->setWorldTransform(table_pose);
  table_->setFriction(1.0);  // Bullet's contact friction is off (see buildRope)
  world_->addRigidBody(table_.get());

  // The gripper: a kinematic body the grasped node is anchored to; it touches nothing else.
  gripper_shape_ = std::make_unique<btSphereShape>(kGripperRadius);
  btTransform gripper_pose;
  gripper_pose.setIdentity();
  gripper_pose.setOrigin(btVector3(0, 0, 0.3));
  gripper_motion_ = std::make_unique<btDefaultMotionState>(gripper_pose);
  gripper_ = std::make_unique<btRigidBody>(
      btRigidBody::btRigidBodyConstructionInfo(0.0, gripper_motion_.get(), gripper_shape_.get()));
  gripper_->setCollisionFlags(gripper_->getCollisionFlags() |
                              btCollisionObject::CF_KINEMATIC_OBJECT |
                              btCollisionObject::CF_NO_CONTACT_RESPONSE);
  gripper_->setActivationState(DISABLE_DEACTIVATION);
  world_->addRigidBody(gripper_.get(), btBroadphaseProxy::SensorTrigger, 0);

  // A straight rope along y where it fits the workspace, else a random one (seed 0).
  if (params_.length_m < params_.workspace_m) {
    rope_common::Polyline straight(2, 2);
    straight << 0.0, -params_.length_m / 2, 0.0, params_.length_m / 2;
    reset(straight);
  } else {
    std::mt19937_64 rng(0);
    resetRandom(rng);
  }
}

RopeWorld::~RopeWorld() {
  if (rope_) {
    world_->removeSoftBody(rope_);
    delete rope_;
  }
  world_->removeRigidBody(gripper_.get());
  world_->removeRigidBody(table_.get());
}

void RopeWorld::buildRope(const rope_common::Polyline& nodes_xyz) {
  if (rope_) {
    world_->removeSoftBody(rope_);
    delete rope_;
    rope_ = nullptr;
  }
  grasped_sim_node_ = -1;
  clamped_first_ = -1;
  clamped_last_ = -2;
  const int n = params_.num_nodes;
  std::vector<btVector3> x(n);
  masses_ = lumpedNodeMasses(n, params_.linear_density_kg_per_m, params_.length_m);
  std::vector<btScalar> m(masses_.data(), masses_.data() + n);
  for (int i = 0; i < n; ++i) x[i] = btVector3(nodes_xyz(i, 0), nodes_xyz(i, 1), nodes_xyz(i, 2));
  rope_ = new btSoftBody(&world_->getWorldInfo(), n, x.data(), m.data());

  // Structural links only, at the rest length of a straight rope of the right length. Bending
  // and friction are forces of their own (rope_mechanics.h), applied before every Bullet step.
  const double segment = params_.length_m / (n - 1);
  rope_->m_materials[0]->m_kLST = kLinkStiffness;
  for (int i = 0; i + 1 < n; ++i) rope_->appendLink(i, i + 1);
  setLinkRestLengths();
  const double substep = params_.time_step_s / params_.substeps;
  bending_ =
      std::make_unique<BendingStep>(masses_, params_.bending_stiffness_nm2, segment, substep);
  btSoftBody::Config& cfg = rope_->m_cfg;
  cfg.piterations = kSolverIterations;
  // Bullet scales velocities by (1 - kDP) at each step: the rate damping_per_s over one step.
  cfg.kDP = 1.0 - std::exp(-params_.damping_per_s * substep);
  // Bullet's contact friction (kDF times the table's friction) off: Coulomb friction is applied
  // as a force instead. (Bullet's own removes a share of the sliding at each solver iteration,
  // whatever the normal force: viscous, with no stiction.)
  cfg.kDF = 0.0;
  cfg.kKHR = kContactHardness;
  // Bullet's default anchor hardness: its anchor corrects velocity and position together, and
  // at 1.0 the two overshoot (the grasped node was seen 9 mm under its gripper).
  cfg.kAHR = 0.7;
  cfg.collisions = btSoftBody::fCollision::SDF_RS;
  // A margin of the rope's radius (Bullet's default 0.25 m would make the rope fly off).
  rope_->getCollisionShape()->setMargin(params_.radius_m);
  rope_->setActivationState(DISABLE_DEACTIVATION);
  world_->addSoftBody(rope_);
}

void RopeWorld::reset(const rope_common::Polyline& planar, bool settle_after) {
  if (planar.rows() < 2 || planar.cols() != 2)
    throw std::invalid_argument(join("reset polyline is ", planar.rows(), " x ", planar.cols(),
                                     ", expected at least 2 rows of x, y"));
  if (!planar.allFinite()) throw std::invalid_argument("reset polyline has a non-finite point");
  const double length = rope_common::polylineLength(planar);
  if (!(length > 1e-6)) throw std::invalid_argument("reset polyline has zero length");
  const Eigen::RowVector2d centroid = planar.colwise().mean();
  const rope_common::Polyline scaled = (planar.rowwise() - centroid) * (params_.length_m / length) +
                                       centroid.replicate(planar.rows(), 1);
  const double half = params_.workspace_m / 2.0;
  const double extent = scaled.cwiseAbs().maxCoeff();
  if (extent > half)
    throw std::invalid_argument(join("reset state reaches ", extent,
                                     " m from the table origin "
                                     "(after scaling to the rope's length), outside the ",
                                     params_.workspace_m, " m workspace"));
  const rope_common::Polyline nodes2d = rope_common::resamplePolyline(scaled, params_.num_nodes);
  rope_common::Polyline nodes(params_.num_nodes, 3);
  nodes.leftCols(2) = nodes2d;
  nodes.col(2).setConstant(params_.radius_m);  // resting on the table
  buildRope(nodes);
  if (settle_after) settle();
  checkStable();
}

namespace {

rope_common::RandomRopeParams randomRopeParams(const RopeParams& params) {
  rope_common::RandomRopeParams random;
  random.length_m = params.length_m;
  random.workspace_m = params.workspace_m;
  return random;
}

}  // namespace

void RopeWorld::resetRandom(std::mt19937_64& rng) {
  reset(rope_common::randomBSplineRope(rng, randomRopeParams(params_)));
}

void RopeWorld::resetRandomNear(std::mt19937_64& start_rng, std::mt19937_64& rng, double radius_m) {
  const rope_common::RandomRopeParams random = randomRopeParams(params_);
  rope_common::Polyline control;
  rope_common::randomBSplineRope(start_rng, random, &control);
  reset(rope_common::perturbedBSplineRope(rng, random, control, radius_m));
}

int RopeWorld::simNodeOfStatePoint(int node) const {
  return static_cast<int>(std::lround(node * (params_.num_nodes - 1) / 64.0));
}

ActionReport RopeWorld::applyAction(int node, const Eigen::Vector2d& displacement_m) {
  if (node < 0 || node >= rope_common::kNumRopePoints)
    throw std::invalid_argument(join("action node is ", node, ", expected 0..64"));
  if (!displacement_m.allFinite())
    throw std::invalid_argument(join("action displacement is (", displacement_m.x(), ", ",
                                     displacement_m.y(), "), expected finite metres"));
  if (displacement_m.norm() > params_.max_displacement_m)
    throw std::invalid_argument(join("action displacement is ", displacement_m.norm(),
                                     " m, longer than max_displacement_m ",
                                     params_.max_displacement_m));
  const int j = simNodeOfStatePoint(node);
  const Eigen::Vector3d start = toEigen(rope_->m_nodes[j].m_x);
  const Eigen::Vector2d target = start.head<2>() + displacement_m;
  if (target.cwiseAbs().maxCoeff() > params_.workspace_m / 2.0)
    throw std::invalid_argument(join("action moves node ", node, " to (", target.x(), ", ",
                                     target.y(), "), outside the ", params_.workspace_m,
                                     " m workspace"));
  release();
  ActionReport report;
  report.sim_node = j;
  const double started = sim_time_s_;

  // Put the gripper on the node, then anchor the node.
  placeGripper(start);
  rope_->appendAnchor(j, gripper_.get(), false, 1.0);
  grasped_sim_node_ = j;

  const Eigen::Vector3d up = start + Eigen::Vector3d(0, 0, params_.grasp_height_m);
  const Eigen::Vector3d over(target.x(), target.y(), up.z());
  const Eigen::Vector3d down(target.x(), target.y(), start.z());
  moveGripperTo(up, report);
  moveGripperTo(over, report);
  moveGripperTo(down, report);
  // Hold the node down a moment before letting go: the rope's tension relaxes against the
  // gripper instead of pulling the released node back.
  const int dwell = static_cast<int>(std::lround(params_.dwell_s / params_.time_step_s));
  for (int k = 0; k < dwell; ++k, ++report.steps) step();
  release();
  const int before = static_cast<int>(std::lround(sim_time_s_ / params_.time_step_s));
  report.settled = settle();
  report.steps += static_cast<int>(std::lround(sim_time_s_ / params_.time_step_s)) - before;
  checkStable();
  report.simulated_s = sim_time_s_ - started;
  return report;
}

void RopeWorld::step() {
  const double substep = params_.time_step_s / params_.substeps;
  for (int k = 0; k < params_.substeps; ++k) {
    applyRopeForces(substep);
    world_->stepSimulation(substep, 0);
  }
  sim_time_s_ += params_.time_step_s;
  if (++steps_since_check_ >= kStabilityCheckEvery) {
    steps_since_check_ = 0;
    checkStable();
  }
}

bool RopeWorld::settle() {
  const int max_steps = static_cast<int>(std::ceil(params_.settle_timeout_s / params_.time_step_s));
  for (int k = 0; k < max_steps; ++k) {
    step();
    if (k >= 2 && maxNodeSpeed() < params_.settle_speed_mps) return true;
  }
  return maxNodeSpeed() < params_.settle_speed_mps;
}

void RopeWorld::applyRopeForces(double step_s) {
  const int n = rope_->m_nodes.size();
  x_.resize(3 * n);
  v_.resize(3 * n);
  dv_.resize(3 * n);
  held_.resize(n);
  for (int j = 0; j < n; ++j) {
    const btSoftBody::Node& node = rope_->m_nodes[j];
    for (int d = 0; d < 3; ++d) {
      x_[3 * j + d] = node.m_x[d];
      v_[3 * j + d] = node.m_v[d];
    }
    held_[j] = anchored(j);
  }
  bending_->velocityChange(x_.data(), v_.data(), held_, dv_.data());
  const double mu = params_.friction_coefficient;
  const double table_half = params_.table_size_m / 2.0;
  for (int j = 0; j < n; ++j) {
    if (held_[j]) continue;
    const double* x = &x_[3 * j];
    double after[3] = {v_[3 * j] + dv_[3 * j], v_[3 * j + 1] + dv_[3 * j + 1],
                       v_[3 * j + 2] + dv_[3 * j + 2]};
    const bool on_table = x[2] <= params_.radius_m + kContactBandM &&
                          std::abs(x[0]) <= table_half && std::abs(x[1]) <= table_half;
    if (on_table && mu > 0.0) {
      // The table carries the node's weight less what bending lifts it by.
      const double normal_per_kg = kGravity - dv_[3 * j + 2] / step_s;
      const Eigen::Vector2d planar =
          coulombFriction({after[0], after[1]}, mu, normal_per_kg, step_s);
      after[0] = planar.x();
      after[1] = planar.y();
    }
    const double per_step = masses_(j) / step_s;
    rope_->addForce(
        btVector3((after[0] - v_[3 * j]) * per_step, (after[1] - v_[3 * j + 1]) * per_step,
                  (after[2] - v_[3 * j + 2]) * per_step),
        j);
  }
}

void RopeWorld::setLinkRestLengths() {
  // Bullet recomputes its constants at the next step when told to (m_bUpdateRtCst, which
  // appendLink and setMass set), and that resets every link's rest length to the distance of the
  // moment: a tight bend in a polyline laid by reset kept a segment at a third of its length for
  // ever. Recompute now, then put the rest lengths back (m_c1, the square, is what the link
  // solver uses).
  rope_->updateConstants();
  rope_->m_bUpdateRtCst = false;
  const double segment = params_.length_m / (params_.num_nodes - 1);
  for (int l = 0; l < rope_->m_links.size(); ++l) {
    rope_->m_links[l].m_rl = segment;
    rope_->m_links[l].m_c1 = segment * segment;
  }
}

bool RopeWorld::anchored(int sim_node) const {
  return sim_node == grasped_sim_node_ || (sim_node >= clamped_first_ && sim_node <= clamped_last_);
}

void RopeWorld::clamp(int first, int last) {
  const int n = rope_->m_nodes.size();
  if (first < 0 || last >= n || first > last)
    throw std::invalid_argument(
        join("clamp range is ", first, "..", last, ", expected within 0..", n - 1));
  unclamp();
  if (grasped_sim_node_ >= first && grasped_sim_node_ <= last) release();
  // A clamped node has no inverse mass: Bullet moves it no more (an anchor would let it give
  // under the rope's moment, and tilt the clamp).
  for (int j = first; j <= last; ++j) {
    rope_->m_nodes[j].m_v.setZero();
    rope_->setMass(j, 0.0);
  }
  setLinkRestLengths();
  clamped_first_ = first;
  clamped_last_ = last;
}

void RopeWorld::unclamp() {
  if (clamped_first_ < 0) return;
  for (int j = clamped_first_; j <= clamped_last_; ++j) rope_->setMass(j, masses_(j));
  setLinkRestLengths();
  clamped_first_ = -1;
  clamped_last_ = -2;
}

void RopeWorld::checkStable() const {
  const double table_half = params_.table_size_m / 2.0;
  for (int j = 0; j < rope_->m_nodes.size(); ++j) {
    const btVector3& x = rope_->m_nodes[j].m_x;
    if (!std::isfinite(x.x()) || !std::isfinite(x.y()) || !std::isfinite(x.z()))
      throw RopeInstabilityError(join("rope node ", j, " is at (", x.x(), ", ", x.y(), ", ", x.z(),
                                      "): the simulation diverged"));
    const bool over_table = std::abs(x.x()) <= table_half && std::abs(x.y()) <= table_half;
    if (over_table && x.z() < -params_.radius_m)
      throw RopeInstabilityError(
          join("rope node ", j, " is ", -x.z(), " m under the table surface"));
  }
  if (stretched()) {
    const double length = currentLength();
    throw RopeStretchError(join(
        "rope is stretched to ", length, " m, ", 100.0 * (length / params_.length_m - 1.0),
        " % over its ", params_.length_m, " m (max_stretch ", 100.0 * params_.max_stretch, " %)"));
  }
}

bool RopeWorld::stretched() const {
  return currentLength() > params_.length_m * (1.0 + params_.max_stretch);
}

rope_common::RopePoints RopeWorld::state() const {
  // Equal steps of rest arc length (the rope's material coordinate): point i is always the same
  // piece of rope, so an action on point i moves that point, even when the rope is stretched by
  // a fraction of a percent somewhere else (which would shift an equal-current-length resampling
  // by millimetres).
  const int n = params_.num_nodes;
  rope_common::RopePoints points;
  for (int i = 0; i < rope_common::kNumRopePoints; ++i) {
    const double u = i * (n - 1) / 64.0;
    const int j = std::min(static_cast<int>(u), n - 2);
    const double t = u - j;
    const btVector3 p = rope_->m_nodes[j].m_x * (1.0 - t) + rope_->m_nodes[j + 1].m_x * t;
    points.row(i) << p.x(), p.y();
  }
  return points;
}

rope_common::Polyline RopeWorld::nodePositions() const {
  rope_common::Polyline nodes(rope_->m_nodes.size(), 3);
  for (int j = 0; j < rope_->m_nodes.size(); ++j) nodes.row(j) = toEigen(rope_->m_nodes[j].m_x);
  return nodes;
}

double RopeWorld::currentLength() const { return rope_common::polylineLength(nodePositions()); }

double RopeWorld::maxNodeSpeed() const {
  double fastest = 0.0;
  for (int j = 0; j < rope_->m_nodes.size(); ++j)
    fastest = std::max(fastest, static_cast<double>(rope_->m_nodes[j].m_v.length()));
  return fastest;
}

}  // namespace panda_bullet_sim
