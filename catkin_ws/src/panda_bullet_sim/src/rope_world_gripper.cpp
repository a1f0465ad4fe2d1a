// RopeWorld's gripper: the kinematic body the arm's TCP carries, and grasping by anchoring one
// node to it (rope_world.h). The rope, resets and stepping are in rope_world.cpp.
#include <algorithm>
#include <cmath>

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

}  // namespace panda_bullet_sim
