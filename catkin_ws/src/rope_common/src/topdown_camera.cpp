#include "rope_common/topdown_camera.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace rope_common {

TopDownCamera::TopDownCamera(double workspace_m, int size_px)
    : workspace_m_(workspace_m), size_px_(size_px) {
  if (!(workspace_m > 0.0) || !std::isfinite(workspace_m))
    throw std::invalid_argument("workspace_m is " + std::to_string(workspace_m) +
                                ", expected a positive length in metres");
  if (size_px <= 0)
    throw std::invalid_argument("size_px is " + std::to_string(size_px) + ", expected > 0");
}

Eigen::Vector2d TopDownCamera::tableToNormalized(const Eigen::Vector2d& xy_m) const {
  const double half = workspace_m_ / 2.0;
  return {-xy_m.y() / half, -xy_m.x() / half};
}

Eigen::Vector2d TopDownCamera::normalizedToTable(const Eigen::Vector2d& n) const {
  const double half = workspace_m_ / 2.0;
  return {-n.y() * half, -n.x() * half};
}

Eigen::Vector2d TopDownCamera::tableToPixel(const Eigen::Vector2d& xy_m) const {
  // align_corners=False: n = (2 u + 1) / size - 1.
  const Eigen::Vector2d n = tableToNormalized(xy_m);
  return ((n.array() + 1.0) * size_px_ - 1.0) / 2.0;
}

Eigen::Vector2d TopDownCamera::pixelToTable(const Eigen::Vector2d& uv) const {
  const Eigen::Vector2d n = (2.0 * uv.array() + 1.0) / size_px_ - 1.0;
  return normalizedToTable(n);
}

bool TopDownCamera::inWorkspace(const Eigen::Vector2d& xy_m) const {
  return xy_m.cwiseAbs().maxCoeff() <= workspace_m_ / 2.0;
}

}  // namespace rope_common
