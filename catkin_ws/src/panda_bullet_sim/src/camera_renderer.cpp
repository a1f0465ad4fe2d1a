#include "panda_bullet_sim/camera_renderer.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace panda_bullet_sim {
namespace {

constexpr int kSupersample = 4;  // top-down images are drawn 4 x larger, then area-averaged
constexpr int kShift = 4;        // fixed-point fractional bits for OpenCV's drawing
constexpr double kShiftScale = 1 << kShift;
constexpr double kGroundPixelM = 0.002;  // resolution of the ground texture for the perspective
const cv::Vec3f kArmRgb(235, 235, 232);  // the Panda's white
const cv::Vec3f kFingerRgb(60, 60, 64);

// Maps table points to a square canvas of side extent_m centred on the origin, oriented like the
// top-down camera (table +x up, +y left).
struct Canvas {
  double extent_m;
  int pixels;
  double scale() const { return pixels / extent_m; }
  cv::Point fixedPoint(double x, double y) const {
    const double u = (extent_m / 2 - y) * scale() - 0.5;
    const double v = (extent_m / 2 - x) * scale() - 0.5;
    return {static_cast<int>(std::lround(u * kShiftScale)),
            static_cast<int>(std::lround(v * kShiftScale))};
  }
  int thickness(double width_m) const {
    return std::max(1, static_cast<int>(std::lround(width_m * scale())));
  }
  // 3 x 3 map from canvas pixels (u, v, 1) to table (x, y, 1).
  Eigen::Matrix3d pixelToTable() const {
    Eigen::Matrix3d m;
    const double s = scale();
    m << 0, -1 / s, extent_m / 2 - 0.5 / s, -1 / s, 0, extent_m / 2 - 0.5 / s, 0, 0, 1;
    return m;
  }
};

cv::Scalar toScalar(const cv::Vec3f& rgb) { return cv::Scalar(rgb[0], rgb[1], rgb[2]); }

cv::Vec3f hsvToRgb(double hue_deg, double saturation, double value) {
  cv::Mat hsv(1, 1, CV_32FC3, cv::Scalar(hue_deg, saturation, value)), rgb;
  cv::cvtColor(hsv, rgb, cv::COLOR_HSV2RGB);
  const cv::Vec3f c = rgb.at<cv::Vec3f>(0, 0);
  return c * 255.0F;
}

// Per-pixel brightness factor 1 + g . (x, y) over a canvas.
void applyLighting(cv::Mat& image, const Canvas& canvas, const Eigen::Vector2d& gradient) {
  if (gradient.isZero()) return;
  cv::Mat factor(image.size(), CV_32FC1);
  for (int v = 0; v < factor.rows; ++v) {
    float* row = factor.ptr<float>(v);
    const double x = canvas.extent_m / 2 - (v + 0.5) / canvas.scale();
    for (int u = 0; u < factor.cols; ++u) {
      const double y = canvas.extent_m / 2 - (u + 0.5) / canvas.scale();
      row[u] = static_cast<float>(std::max(0.2, 1.0 + gradient.x() * x + gradient.y() * y));
    }
  }
  cv::Mat factor3;
  cv::merge(std::vector<cv::Mat>{factor, factor, factor}, factor3);
  cv::multiply(image, factor3, image);
}

void addNoise(cv::Mat& image_float, double sigma, std::mt19937_64& rng) {
  if (sigma <= 0.0) return;
  std::normal_distribution<float> noise(0.0F, static_cast<float>(sigma));
  for (int v = 0; v < image_float.rows; ++v) {
    auto* row = image_float.ptr<cv::Vec3f>(v);
    for (int u = 0; u < image_float.cols; ++u)
      row[u] += cv::Vec3f(noise(rng), noise(rng), noise(rng));
  }
}

cv::Mat toRgb8(const cv::Mat& image_float) {
  cv::Mat out;
  image_float.convertTo(out, CV_8UC3);  // saturates to 0..255
  return out;
}

}  // namespace

Domain parseDomain(const std::string& name) {
  if (name == "plain") return Domain::kPlain;
  if (name == "real") return Domain::kReal;
  throw std::invalid_argument("domain is '" + name + "', expected plain or real");
}

std::string domainName(Domain domain) { return domain == Domain::kPlain ? "plain" : "real"; }

Appearance Appearance::plain() { return Appearance(); }

Appearance Appearance::without(const std::string& factors) const {
  const Appearance plain_look = plain();
  Appearance a = *this;
  std::stringstream list(factors);
  std::string factor;
  while (std::getline(list, factor, ',')) {
    if (factor == "arm") {
      a.draw_arm = false;
    } else if (factor == "distractors") {
      a.distractors.clear();
    } else if (factor == "texture") {
      a.texture_strength = plain_look.texture_strength;
    } else if (factor == "colours") {
      a.rope_rgb = plain_look.rope_rgb;
      a.rope_rgb2 = plain_look.rope_rgb2;
      a.stripe_period_m = plain_look.stripe_period_m;
      a.two_halves = plain_look.two_halves;
      a.table_rgb = plain_look.table_rgb;
    } else if (factor == "light") {
      a.light_gradient = plain_look.light_gradient;
    } else if (factor == "shadow") {
      a.shadow_strength = plain_look.shadow_strength;
    } else if (factor == "noise") {
      a.noise_sigma = plain_look.noise_sigma;
    } else {
      throw std::invalid_argument("appearance factor is '" + factor +
                                  "', expected arm, distractors, texture, colours, light, "
                                  "shadow or noise");
    }
  }
  return a;
}

Appearance Appearance::randomReal(std::mt19937_64& rng, double workspace_m) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto range = [&](double low, double high) { return low + (high - low) * unit(rng); };
  Appearance a;
  // Table first, then a rope colour that stands out from it (real ropes do, or no camera would
  // see them either).
  const bool dark_table = unit(rng) < 0.3;
  a.table_rgb =
      hsvToRgb(range(0, 360), range(0.0, 0.35), dark_table ? range(0.15, 0.4) : range(0.6, 1.0));
  for (int attempt = 0; attempt < 50; ++attempt) {
    a.rope_rgb = hsvToRgb(range(0, 360), range(0.4, 1.0), range(0.3, 1.0));
    if (cv::norm(a.rope_rgb - a.table_rgb) > 90.0) break;
  }
  a.rope_rgb2 = a.rope_rgb;
  const double style = unit(rng);
  if (style < 0.5) {
    a.rope_rgb2 = hsvToRgb(range(0, 360), range(0.3, 1.0), range(0.4, 1.0));
    if (style < 0.25)
      a.stripe_period_m = range(0.02, 0.1);
    else
      a.two_halves = true;
  }
  a.texture_strength = range(0.0, 0.5);
  a.texture_scale_m = range(0.01, 0.2);
  a.texture_seed = static_cast<unsigned>(rng());
  a.light_gradient = Eigen::Vector2d(range(-0.6, 0.6), range(-0.6, 0.6));
  a.shadow_strength = range(0.0, 0.5);
  a.shadow_offset_m = Eigen::Vector2d(range(-0.015, 0.015), range(-0.015, 0.015));
  a.noise_sigma = range(0.0, 8.0);
  const int distractors = static_cast<int>(range(0, 4.99));
  for (int i = 0; i < distractors; ++i) {
    Distractor d;
    d.centre_m = Eigen::Vector2d(range(-0.5, 0.5), range(-0.5, 0.5)) * workspace_m;
    d.size_m = Eigen::Vector2d(range(0.03, 0.15), range(0.03, 0.15));
    d.angle_rad = range(0, M_PI);
    d.rgb = hsvToRgb(range(0, 360), range(0, 1), range(0.2, 1));
    d.ellipse = unit(rng) < 0.5;
    a.distractors.push_back(d);
  }
  a.draw_arm = unit(rng) < 0.7;
  return a;
}

PerspectiveCamera PerspectiveCamera::lookingAt(const Eigen::Vector3d& eye_m,
                                               const Eigen::Vector3d& target_m) {
  PerspectiveCamera camera;
  const Eigen::Vector3d z = (target_m - eye_m).normalized();  // optical axis
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());      // image right, level
  if (x.norm() < 1e-9) x = -Eigen::Vector3d::UnitY();         // looking straight down
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // image down
  camera.pose_in_table.linear().col(0) = x;
  camera.pose_in_table.linear().col(1) = y;
  camera.pose_in_table.linear().col(2) = z;
  camera.pose_in_table.translation() = eye_m;
  return camera;
}

bool PerspectiveCamera::project(const Eigen::Vector3d& point_table_m,
                                Eigen::Vector2d* pixel) const {
  const Eigen::Vector3d p = pose_in_table.inverse() * point_table_m;
  if (p.z() <= 1e-6) return false;
  *pixel = Eigen::Vector2d(fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy);
  return true;
}

Eigen::Matrix3d PerspectiveCamera::tableHomography() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  const Eigen::Isometry3d table_in_camera = pose_in_table.inverse();
  Eigen::Matrix3d rt;
  rt.col(0) = table_in_camera.linear().col(0);
  rt.col(1) = table_in_camera.linear().col(1);
  rt.col(2) = table_in_camera.translation();
  return k * rt;
}

CameraRenderer::CameraRenderer(const rope_common::TopDownCamera& topdown, double rope_radius_m,
                               const PandaKinematics& kinematics)
    : topdown_(topdown), rope_radius_m_(rope_radius_m), kinematics_(kinematics) {
  if (!(rope_radius_m > 0.0))
    throw std::invalid_argument("rope_radius_m is " + std::to_string(rope_radius_m));
}

std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> CameraRenderer::armSegments(
    const JointVector& q) const {
  // (end point in table, radius in metres in .second.x()): capsules along the kinematic chain.
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> capsules;
  const Eigen::Isometry3d& base = kinematics_.baseInTable();
  const auto links = kinematics_.linkPoses(q);
  std::vector<Eigen::Vector3d> chain{base.translation()};
  for (const auto& pose : links) {
    const Eigen::Vector3d p = base * pose.translation();
    if ((p - chain.back()).norm() > 1e-3) chain.push_back(p);
  }
  for (std::size_t i = 1; i < chain.size(); ++i) capsules.emplace_back(chain[i - 1], chain[i]);
  // The hand, then two fingers 4 cm apart across the hand's y axis, down to the TCP.
  const Eigen::Isometry3d hand = base * kinematics_.handPose(q);
  const Eigen::Vector3d hand_bottom = hand * Eigen::Vector3d(0, 0, 0.06);
  capsules.emplace_back(hand.translation(), hand_bottom);
  for (const double side : {-0.02, 0.02}) {
    capsules.emplace_back(hand * Eigen::Vector3d(0, side, 0.06),
                          hand * Eigen::Vector3d(0, side, PandaKinematics::kTcpOffsetM));
  }
  return capsules;
}

cv::Mat CameraRenderer::renderGround(const rope_common::Polyline& nodes,
                                     const Appearance& appearance, const JointVector& q,
                                     double extent_m, int pixels) const {
  const Canvas canvas{extent_m, pixels};
  cv::Mat image(pixels, pixels, CV_32FC3, toScalar(appearance.table_rgb));
  if (appearance.texture_strength > 0.0) {
    std::mt19937_64 texture_rng(appearance.texture_seed);
    std::uniform_real_distribution<float> unit(0.0F, 1.0F);
    const int cells =
        std::max(2, static_cast<int>(std::ceil(extent_m / appearance.texture_scale_m)));
    cv::Mat coarse(cells, cells, CV_32FC1);
    for (int v = 0; v < cells; ++v)
      for (int u = 0; u < cells; ++u) coarse.at<float>(v, u) = unit(texture_rng);
    cv::Mat fine;
    cv::resize(coarse, fine, image.size(), 0, 0, cv::INTER_CUBIC);
    fine = 1.0 + appearance.texture_strength * (fine - 0.5);
    cv::Mat fine3;
    cv::merge(std::vector<cv::Mat>{fine, fine, fine}, fine3);
    cv::multiply(image, fine3, image);
  }
  for (const auto& d : appearance.distractors) {
    const cv::Point c = canvas.fixedPoint(d.centre_m.x(), d.centre_m.y());
    const cv::Size axes(static_cast<int>(d.size_m.x() / 2 * canvas.scale() * kShiftScale),
                        static_cast<int>(d.size_m.y() / 2 * canvas.scale() * kShiftScale));
    const double angle_deg = d.angle_rad * 180.0 / M_PI;
    if (d.ellipse) {
      cv::ellipse(image, c, axes, angle_deg, 0, 360, toScalar(d.rgb), cv::FILLED, cv::LINE_AA,
                  kShift);
    } else {
      cv::RotatedRect box(cv::Point2f(c.x / kShiftScale, c.y / kShiftScale),
                          cv::Size2f(axes.width * 2 / kShiftScale, axes.height * 2 / kShiftScale),
                          static_cast<float>(angle_deg));
      cv::Point2f corners[4];
      box.points(corners);
      std::vector<cv::Point> polygon;
      for (const auto& p : corners)
        polygon.emplace_back(static_cast<int>(p.x * kShiftScale),
                             static_cast<int>(p.y * kShiftScale));
      cv::fillConvexPoly(image, polygon, toScalar(d.rgb), cv::LINE_AA, kShift);
    }
  }
  const int rope_thickness = canvas.thickness(2.0 * rope_radius_m_);
  // Shadows: the rope's (and the arm's) outline, offset and darkened, under the rope.
  if (appearance.shadow_strength > 0.0) {
    cv::Mat shade(image.size(), CV_32FC1, cv::Scalar(0));
    const Eigen::Vector2d o = appearance.shadow_offset_m;
    for (Eigen::Index i = 1; i < nodes.rows(); ++i)
      cv::line(shade, canvas.fixedPoint(nodes(i - 1, 0) + o.x(), nodes(i - 1, 1) + o.y()),
               canvas.fixedPoint(nodes(i, 0) + o.x(), nodes(i, 1) + o.y()), cv::Scalar(1),
               rope_thickness, cv::LINE_AA, kShift);
    if (appearance.draw_arm) {
      for (const auto& [a, b] : armSegments(q)) {
        const Eigen::Vector2d s = o * (1.0 + 10.0 * std::max(a.z(), b.z()));
        cv::line(shade, canvas.fixedPoint(a.x() + s.x(), a.y() + s.y()),
                 canvas.fixedPoint(b.x() + s.x(), b.y() + s.y()), cv::Scalar(1),
                 canvas.thickness(0.1), cv::LINE_AA, kShift);
      }
    }
    const int blur = std::max(1, canvas.thickness(0.01)) | 1;
    cv::GaussianBlur(shade, shade, cv::Size(blur, blur), 0);
    cv::Mat factor = 1.0 - appearance.shadow_strength * shade, factor3;
    cv::merge(std::vector<cv::Mat>{factor, factor, factor}, factor3);
    cv::multiply(image, factor3, image);
  }
  // The rope, segment by segment (colour along its length).
  double arc = 0.0;
  const double length = rope_common::polylineLength(nodes);
  for (Eigen::Index i = 1; i < nodes.rows(); ++i) {
    const double segment = (nodes.row(i) - nodes.row(i - 1)).norm();
    const double middle = arc + segment / 2;
    arc += segment;
    bool second = false;
    if (appearance.two_halves) second = middle > length / 2;
    if (appearance.stripe_period_m > 0.0)
      second = static_cast<long>(std::floor(middle / appearance.stripe_period_m)) % 2 == 1;
    cv::line(image, canvas.fixedPoint(nodes(i - 1, 0), nodes(i - 1, 1)),
             canvas.fixedPoint(nodes(i, 0), nodes(i, 1)),
             toScalar(second ? appearance.rope_rgb2 : appearance.rope_rgb), rope_thickness,
             cv::LINE_AA, kShift);
  }
  return image;
}

cv::Mat CameraRenderer::renderTopDown(const rope_common::Polyline& nodes,
                                      const Appearance& appearance, const JointVector& q,
                                      std::mt19937_64& noise_rng) const {
  const int pixels = topdown_.sizePx() * kSupersample;
  const Canvas canvas{topdown_.workspaceM(), pixels};
  cv::Mat image = renderGround(nodes, appearance, q, canvas.extent_m, pixels);
  if (appearance.draw_arm) {
    // Orthographic from above: higher links drawn last, over lower ones and the rope.
    auto capsules = armSegments(q);
    std::stable_sort(capsules.begin(), capsules.end(), [](const auto& a, const auto& b) {
      return std::max(a.first.z(), a.second.z()) < std::max(b.first.z(), b.second.z());
    });
    for (std::size_t i = 0; i < capsules.size(); ++i) {
      const auto& [a, b] = capsules[i];
      const bool finger = (b - a).norm() < 0.05 && std::min(a.z(), b.z()) < 0.1;
      const double width = finger ? 0.02 : 0.11;
      cv::line(image, canvas.fixedPoint(a.x(), a.y()), canvas.fixedPoint(b.x(), b.y()),
               toScalar(finger ? kFingerRgb : kArmRgb), canvas.thickness(width), cv::LINE_AA,
               kShift);
    }
  }
  applyLighting(image, canvas, appearance.light_gradient);
  cv::Mat small;
  cv::resize(image, small, cv::Size(topdown_.sizePx(), topdown_.sizePx()), 0, 0, cv::INTER_AREA);
  addNoise(small, appearance.noise_sigma, noise_rng);
  return toRgb8(small);
}

cv::Mat CameraRenderer::renderPerspective(const rope_common::Polyline& nodes,
                                          const Appearance& appearance, const JointVector& q,
                                          const PerspectiveCamera& camera,
                                          std::mt19937_64& noise_rng) const {
  const double extent = 2.0 * topdown_.workspaceM();
  const int pixels = static_cast<int>(std::ceil(extent / kGroundPixelM));
  const Canvas canvas{extent, pixels};
  cv::Mat ground = renderGround(nodes, appearance, q, extent, pixels);
  applyLighting(ground, canvas, appearance.light_gradient);
  const Eigen::Matrix3d h = camera.tableHomography() * canvas.pixelToTable();
  cv::Mat hm(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) hm.at<double>(r, c) = h(r, c);
  cv::Mat image;
  cv::warpPerspective(ground, image, hm, cv::Size(camera.width, camera.height), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar(90, 90, 95));  // the floor beyond the table
  if (appearance.draw_arm) {
    auto capsules = armSegments(q);
    const Eigen::Vector3d eye = camera.pose_in_table.translation();
    // Far capsules first.
    std::sort(capsules.begin(), capsules.end(), [&](const auto& a, const auto& b) {
      return ((a.first + a.second) / 2 - eye).norm() > ((b.first + b.second) / 2 - eye).norm();
    });
    for (const auto& [a, b] : capsules) {
      Eigen::Vector2d pa, pb;
      if (!camera.project(a, &pa) || !camera.project(b, &pb)) continue;
      const double depth = ((a + b) / 2 - eye).norm();
      const bool finger = (b - a).norm() < 0.05 && std::min(a.z(), b.z()) < 0.1;
      const double width_px = (finger ? 0.02 : 0.11) * camera.fx / depth;
      cv::line(
          image,
          cv::Point(static_cast<int>(pa.x() * kShiftScale), static_cast<int>(pa.y() * kShiftScale)),
          cv::Point(static_cast<int>(pb.x() * kShiftScale), static_cast<int>(pb.y() * kShiftScale)),
          toScalar(finger ? kFingerRgb : kArmRgb), std::max(1, static_cast<int>(width_px)),
          cv::LINE_AA, kShift);
    }
  }
  addNoise(image, appearance.noise_sigma, noise_rng);
  return toRgb8(image);
}

}  // namespace panda_bullet_sim
