// RopeWorld's gripper: the kinematic body the arm's TCP carries, and grasping by anchoring one
// node to it (rope_world.h). The rope, resets and stepping are in rope_world.cpp.
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <BulletSoftBody/btSoftRigidDynamicsWorld.h>
#include <btBulletDynamicsCommon.h>

#include "bullet_eigen.h"
#include "panda_bullet_sim/rope_world.h"

namespace panda_bullet_sim {

void RopeWorld::moveGripperTo(const Eigen::Vector3d& target, ActionReport& report) {
  const Eigen::Vector3d from = gripperPosition();
  const double distance = (target - from).norm();
  if (distance < 1e-9) return;
  // A cosine speed profile: its peak, pi/2 times the mean, stays at max_speed_mps.
  const double duration = M_PI / 2.0 * distance / params_.max_speed_mps;
  const int steps = std::max(1, static_cast<int>(std::ceil(duration / params_.time_step_s)));
  for (int k = 1; k <= steps; ++k) {
    const double s = 0.5 - 0.5 * std::cos(M_PI * k / steps);
    setGripperPosition(from + s * (target - from));
    step();
    ++report.steps;
  }
}

void RopeWorld::setGripperPosition(const Eigen::Vector3d& tcp_m) {
  btTransform pose;
  pose.setIdentity();
  pose.setOrigin(toBt(tcp_m));
  gripper_motion_->setWorldTransform(pose);
}

Eigen::Vector3d RopeWorld::gripperPosition() const {
  btTransform pose;
  gripper_motion_->getWorldTransform(pose);
  return toEigen(pose.getOrigin());
}

void RopeWorld::placeGripper(const Eigen::Vector3d& tcp_m) {
  // Moves the body itself, not only its motion state, and without a jump in its velocity: the
  // anchor's offset is taken from the body's pose when it is made.
  btTransform pose;
  pose.setIdentity();
  pose.setOrigin(toBt(tcp_m));
  gripper_motion_->setWorldTransform(pose);
  gripper_->setWorldTransform(pose);
  gripper_->setInterpolationWorldTransform(pose);
  gripper_->setLinearVelocity(btVector3(0, 0, 0));
}

int RopeWorld::grasp(double capture_radius_m) {
  release();
  placeGripper(gripperPosition());
  const btVector3 tcp = toBt(gripperPosition());
  int best = -1;
  double best_distance = capture_radius_m;
  for (int j = 0; j < rope_->m_nodes.size(); ++j) {
    const double d = (rope_->m_nodes[j].m_x - tcp).length();
    if (d <= best_distance) {
      best = j;
      best_distance = d;
    }
  }
  if (best < 0) return -1;
  rope_->appendAnchor(best, gripper_.get(), false, 1.0);
  grasped_sim_node_ = best;
  return graspedNode();
}

void RopeWorld::release() {
  // btSoftBody::removeAnchor removes only deformable-solver anchors (Bullet 3): remove the
  // classic anchor by hand, and clear the node's "attached" flag, without which Bullet never
  // lets it touch the table again.
  if (grasped_sim_node_ >= 0) {
    btSoftBody::Node* node = &rope_->m_nodes[grasped_sim_node_];
    for (int a = rope_->m_anchors.size() - 1; a >= 0; --a)
      if (rope_->m_anchors[a].m_node == node) rope_->m_anchors.removeAtIndex(a);
    node->m_battach = 0;
  }
  grasped_sim_node_ = -1;
}

int RopeWorld::graspedNode() const {
  if (grasped_sim_node_ < 0) return -1;
  return static_cast<int>(std::lround(grasped_sim_node_ * 64.0 / (params_.num_nodes - 1)));
}

namespace {

[[noreturn]] void badPath(const std::string& what) {
  throw std::invalid_argument("gripper path: " + what);
}

}  // namespace

void GripperPath::validate() const {
  if (time_s.size() < 2)
    badPath("has " + std::to_string(time_s.size()) + " samples, expected >= 2");
  if (tcp_m.size() != time_s.size())
    badPath(std::to_string(time_s.size()) + " times but " + std::to_string(tcp_m.size()) +
            " positions");
  for (std::size_t k = 0; k < time_s.size(); ++k) {
    if (!std::isfinite(time_s[k]) || !tcp_m[k].allFinite())
      badPath("sample " + std::to_string(k) + " is not finite");
    if (k > 0 && !(time_s[k] > time_s[k - 1])) {
      std::ostringstream what;
      what << "time " << k << " is " << time_s[k] << " s, not after time " << k - 1 << " ("
           << time_s[k - 1] << " s)";
      badPath(what.str());
    }
  }
  if (from_s > time_s.front() || until_s < time_s.back()) {  // false for NaN
    std::ostringstream what;
    what << "replays " << from_s << ".." << until_s << " s, expected from at most "
         << time_s.front() << " s until at least " << time_s.back() << " s";
    badPath(what.str());
  }
  if (!(grasp_time_s >= time_s.front() && grasp_time_s <= release_time_s &&
        release_time_s <= time_s.back())) {
    std::ostringstream what;
    what << "grasp at " << grasp_time_s << " s and release at " << release_time_s
         << " s, expected in order within its times " << time_s.front() << ".." << time_s.back()
         << " s";
    badPath(what.str());
  }
}

Eigen::Vector3d GripperPath::at(double t) const {
  if (t <= time_s.front()) return tcp_m.front();
  if (t >= time_s.back()) return tcp_m.back();
  const auto after = std::upper_bound(time_s.begin(), time_s.end(), t);
  const std::size_t k = static_cast<std::size_t>(after - time_s.begin());
  const double s = (t - time_s[k - 1]) / (time_s[k] - time_s[k - 1]);
  return tcp_m[k - 1] + s * (tcp_m[k] - tcp_m[k - 1]);
}

ActionReport RopeWorld::followPath(const GripperPath& path) {
  path.validate();
  release();
  ActionReport report;
  const double started = sim_time_s_;
  placeGripper(path.tcp_m.front());
  bool grasped = false, released = false;
  // Physics step k runs from t_k to t_k + time_step_s with the gripper sent where the path is at
  // t_k, as sim_node sends the arm's trajectory sampled at the step's start.
  const double from = std::isnan(path.from_s) ? path.time_s.front() : path.from_s;
  const double until = std::isnan(path.until_s) ? path.time_s.back() : path.until_s;
  const int steps = static_cast<int>(std::ceil((until - from) / params_.time_step_s - 1e-9));
  for (int k = 0; k < steps; ++k) {
    const double t = from + k * params_.time_step_s;
    if (!grasped && t >= path.grasp_time_s) {
      grasped = true;
      grasp(std::numeric_limits<double>::infinity());
      report.sim_node = grasped_sim_node_;
    }
    if (grasped && !released && t >= path.release_time_s) {
      released = true;
      release();
    }
    setGripperPosition(path.at(t));
    step();
    ++report.steps;
  }
  release();
  if (std::isnan(path.until_s)) {
    const int before = static_cast<int>(std::lround(sim_time_s_ / params_.time_step_s));
    report.settled = settle();
    report.steps += static_cast<int>(std::lround(sim_time_s_ / params_.time_step_s)) - before;
  } else {
    report.settled = maxNodeSpeed() < params_.settle_speed_mps;
  }
  checkStable();
  report.simulated_s = sim_time_s_ - started;
  return report;
}

}  // namespace panda_bullet_sim
