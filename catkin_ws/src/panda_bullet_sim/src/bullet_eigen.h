// Eigen and Bullet vectors, one into the other, for RopeWorld's sources (not installed).
#pragma once

#include <LinearMath/btVector3.h>
#include <Eigen/Dense>

namespace panda_bullet_sim {

inline btVector3 toBt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
inline Eigen::Vector3d toEigen(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace panda_bullet_sim
