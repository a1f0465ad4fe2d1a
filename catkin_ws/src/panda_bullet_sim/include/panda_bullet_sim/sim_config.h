// The simulated cell's fixed geometry: where the Panda's base stands and where the perspective
// camera looks from. sim_node takes both as parameters; these are the defaults.
#pragma once

#include <Eigen/Geometry>

#include "panda_bullet_sim/camera_renderer.h"

namespace panda_bullet_sim {

/// panda_link0 in `table`: on the table's surface, 0.5 m behind the workspace centre (at the
/// near edge of a 1 m workspace), facing +x.
inline Eigen::Isometry3d defaultBaseInTable() {
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() << -0.5, 0.0, 0.0;
  return base;
}

/// A Kinect-like camera 1.0 m above the table, 0.9 m beyond the workspace centre, looking at it.
inline PerspectiveCamera defaultPerspectiveCamera() {
  return PerspectiveCamera::lookingAt(Eigen::Vector3d(0.9, 0.0, 1.0), Eigen::Vector3d::Zero());
}

}  // namespace panda_bullet_sim
