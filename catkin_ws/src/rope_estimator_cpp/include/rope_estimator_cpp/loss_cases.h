// The shared image-loss test vectors (written by rope_learning_py's make_image_loss_vectors):
// reading a case file and evaluating each case with the C++ loss.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "rope_estimator_cpp/image_loss.h"

namespace rope_estimator_cpp {

struct LossCase {
  std::string image_path;
  cv::Mat rgb;  ///< CV_8UC3, RGB
  PixelPoints points;
  ImageLossOptions options;
  double torch_loss = 0.0;  ///< what the torch twin gave
  PixelPoints torch_gradient;
};

/// Reads cases.json and its PNG images. Throws std::runtime_error naming the file and the field.
std::vector<LossCase> readLossCases(const std::string& cases_json);

}  // namespace rope_estimator_cpp
