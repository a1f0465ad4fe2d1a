// Renders the rope scene with OpenCV: (a) the ideal top-down 224 x 224 view of the workspace
// (rope_common::TopDownCamera) for datasets, (b) a perspective camera (640 x 480 pinhole, like a
// Kinect) at an oblique pose above the table, for the rectification pipeline. Two appearance
// domains: `plain` (solid red rope on white, as the paper's pretraining renders) and `real`,
// which randomises what real images vary in. ROS-free; images are RGB (CV_8UC3).
#pragma once

#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "panda_model/panda_kinematics.h"
#include "rope_common/rope_geometry.h"
#include "rope_common/topdown_camera.h"

namespace panda_bullet_sim {

// The simulated arm is the panda_model one (the executor plans with the same kinematics).
using panda_model::JointVector;
using panda_model::kPandaJoints;
using panda_model::PandaKinematics;
using panda_model::PandaLimits;

enum class Domain { kPlain, kReal };

/// "plain" or "real"; throws std::invalid_argument naming the value otherwise.
Domain parseDomain(const std::string& name);
std::string domainName(Domain domain);

/// Everything the `real` domain randomises, drawn once per image (or per sequence) from a seed.
struct Appearance {
  cv::Vec3f rope_rgb{220, 30, 30};     ///< first rope colour, 0..255
  cv::Vec3f rope_rgb2{220, 30, 30};    ///< second colour (two-coloured or striped ropes)
  double stripe_period_m = 0.0;        ///< 0: one colour; else colour changes every period
  bool two_halves = false;             ///< first half one colour, second half the other
  cv::Vec3f table_rgb{255, 255, 255};  ///< table base colour
  double texture_strength = 0.0;       ///< 0..1, amplitude of the table's texture
  double texture_scale_m = 0.05;       ///< size of the texture's features, metres
  unsigned texture_seed = 0;
  Eigen::Vector2d light_gradient{0, 0};  ///< brightness change per metre along x, y (fraction)
  double shadow_strength = 0.0;          ///< 0..1, darkness of the rope's and arm's shadows
  Eigen::Vector2d shadow_offset_m{0, 0};
  double noise_sigma = 0.0;  ///< sensor noise, 0..255 units
  struct Distractor {
    Eigen::Vector2d centre_m;
    Eigen::Vector2d size_m;
    double angle_rad;
    cv::Vec3f rgb;
    bool ellipse;
  };
  std::vector<Distractor> distractors;
  bool draw_arm = false;  ///< draw the Panda (given joint angles) over the rope

  /// The plain domain's fixed look.
  static Appearance plain();
  /// This look with the named factors (a comma-separated list of arm, distractors, texture,
  /// colours, light, shadow, noise) set to the plain domain's: the real domain's factors one at a
  /// time, for finding which of them a network fails on. Throws std::invalid_argument naming an
  /// unknown factor.
  Appearance without(const std::string& factors) const;
  /// A random look of the real domain inside a workspace of side workspace_m.
  static Appearance randomReal(std::mt19937_64& rng, double workspace_m);
};

/// A pinhole camera looking at the table.
struct PerspectiveCamera {
  int width = 640, height = 480;
  double fx = 525.0, fy = 525.0, cx = 319.5, cy = 239.5;  ///< pixels (a Kinect's)
  /// Pose of the optical frame (z forward, x right, y down) in `table`.
  Eigen::Isometry3d pose_in_table = Eigen::Isometry3d::Identity();

  /// A camera at `eye_m` (table frame) looking at `target_m`, image x roughly along -y_table.
  static PerspectiveCamera lookingAt(const Eigen::Vector3d& eye_m, const Eigen::Vector3d& target_m);
  /// Pixel of a table-frame point; false when it is behind the camera.
  bool project(const Eigen::Vector3d& point_table_m, Eigen::Vector2d* pixel) const;
  /// 3 x 3 homography from table-plane points (x, y, 1) in metres to pixels.
  Eigen::Matrix3d tableHomography() const;
};

class CameraRenderer {
 public:
  /// @param rope_radius_m rope radius for drawing
  CameraRenderer(const rope_common::TopDownCamera& topdown, double rope_radius_m,
                 const PandaKinematics& kinematics);

  /// The ideal top-down image (size_px square). `nodes` is the rope's centre line (x, y[, z]) in
  /// `table`, `q` the arm's joints (used when appearance.draw_arm).
  cv::Mat renderTopDown(const rope_common::Polyline& nodes, const Appearance& appearance,
                        const JointVector& q, std::mt19937_64& noise_rng) const;
  /// The perspective view of the same scene.
  cv::Mat renderPerspective(const rope_common::Polyline& nodes, const Appearance& appearance,
                            const JointVector& q, const PerspectiveCamera& camera,
                            std::mt19937_64& noise_rng) const;

 private:
  // The table with its texture, shadows, distractors and the rope, seen from above: a canvas of
  // `pixels` square covering a square of side extent_m centred on the table origin.
  cv::Mat renderGround(const rope_common::Polyline& nodes, const Appearance& appearance,
                       const JointVector& q, double extent_m, int pixels) const;
  // Arm capsules (centre points in table and radius in metres), from the base to the fingers.
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> armSegments(const JointVector& q) const;

  rope_common::TopDownCamera topdown_;
  double rope_radius_m_;
  PandaKinematics kinematics_;
};

}  // namespace panda_bullet_sim
