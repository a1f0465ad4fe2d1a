#include "rope_estimator_cpp/loss_cases.h"

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace rope_estimator_cpp {
namespace {

PixelPoints toPoints(const nlohmann::json& rows, const std::string& field) {
  if (!rows.is_array() || rows.size() < 2)
    throw std::runtime_error(field + " is not a list of at least 2 [u, v] pairs");
  PixelPoints p(static_cast<Eigen::Index>(rows.size()), 2);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (!rows[i].is_array() || rows[i].size() != 2)
      throw std::runtime_error(field + "[" + std::to_string(i) + "] is not a [u, v] pair");
    p(static_cast<Eigen::Index>(i), 0) = rows[i][0].get<double>();
    p(static_cast<Eigen::Index>(i), 1) = rows[i][1].get<double>();
  }
  return p;
}

}  // namespace

std::vector<LossCase> readLossCases(const std::string& cases_json) {
  std::ifstream in(cases_json);
  if (!in) throw std::runtime_error("cannot read " + cases_json);
  nlohmann::json root;
  try {
    in >> root;
  } catch (const nlohmann::json::exception& error) {
    throw std::runtime_error(cases_json + ": " + error.what());
  }
  const std::filesystem::path dir = std::filesystem::path(cases_json).parent_path();
  std::vector<LossCase> cases;
  for (const auto& c : root.at("cases")) {
    LossCase lc;
    lc.image_path = (dir / c.at("image").get<std::string>()).string();
    const cv::Mat bgr = cv::imread(lc.image_path, cv::IMREAD_COLOR);
    if (bgr.empty()) throw std::runtime_error("cannot read image " + lc.image_path);
    cv::cvtColor(bgr, lc.rgb, cv::COLOR_BGR2RGB);
    lc.points = toPoints(c.at("points_px"), lc.image_path + " points_px");
    lc.options.sigma_px = c.at("sigma_px").get<double>();
    const std::string kind = c.at("kind").get<std::string>();
    if (kind != "gmm" && kind != "l2")
      throw std::runtime_error(lc.image_path + ": kind is '" + kind + "', expected gmm or l2");
    lc.options.kind = kind == "gmm" ? LossKind::kGmm : LossKind::kL2;
    lc.options.clip_occlusion = c.at("clip_occlusion").get<bool>();
    lc.torch_loss = c.at("torch_loss").get<double>();
    lc.torch_gradient = toPoints(c.at("torch_gradient"), lc.image_path + " torch_gradient");
    cases.push_back(lc);
  }
  return cases;
}

}  // namespace rope_estimator_cpp
