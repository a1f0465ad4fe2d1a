// The ideal top-down camera every node shares (DESIGN.md): a square image of size_px x size_px
// covering a square workspace of side workspace_m centred on the `table` origin. The robot stands
// at the bottom of the image: table +x (away from the robot) points up in the image, table +y
// (the robot's left) points left.
//
// Three coordinate systems:
//   table (x, y) in metres;
//   pixels (u, v): u to the right, v down, the centre of pixel (i, j) at (i, j) (OpenCV);
//   normalised (nx, ny) in [-1, 1]: -1 and 1 are the outer edges of the image, as torch's
//   affine_grid/grid_sample with align_corners=False; nx = -y / (workspace_m / 2), ny = -x / (...).
#pragma once

#include <Eigen/Core>

namespace rope_common {

class TopDownCamera {
 public:
  /// @param workspace_m side of the square workspace, metres (> 0)
  /// @param size_px side of the image, pixels (> 0; 224 for the perception network)
  explicit TopDownCamera(double workspace_m, int size_px = 224);

  double workspaceM() const { return workspace_m_; }
  int sizePx() const { return size_px_; }
  /// Metres per pixel.
  double metresPerPixel() const { return workspace_m_ / size_px_; }

  /// Table point (metres) to normalised image coordinates.
  Eigen::Vector2d tableToNormalized(const Eigen::Vector2d& xy_m) const;
  /// Normalised image coordinates to the table point (metres).
  Eigen::Vector2d normalizedToTable(const Eigen::Vector2d& n) const;
  /// Table point (metres) to pixel coordinates.
  Eigen::Vector2d tableToPixel(const Eigen::Vector2d& xy_m) const;
  /// Pixel coordinates to the table point (metres).
  Eigen::Vector2d pixelToTable(const Eigen::Vector2d& uv) const;
  /// Whether a table point lies inside the workspace square.
  bool inWorkspace(const Eigen::Vector2d& xy_m) const;

 private:
  double workspace_m_;
  int size_px_;
};

}  // namespace rope_common
