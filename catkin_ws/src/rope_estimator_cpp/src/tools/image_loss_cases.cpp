// image_loss_cases: evaluates the shared image-loss test vectors with the C++ loss and writes the
// results as JSON (for the torch side's test to compare with).
//   rosrun rope_estimator_cpp image_loss_cases --cases DIR/cases.json --out RESULTS.json
#include <fstream>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>

#include "rope_estimator_cpp/loss_cases.h"

int main(int argc, char** argv) {
  std::string cases_path, out_path;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string arg = argv[i];
    if (arg == "--cases")
      cases_path = argv[i + 1];
    else if (arg == "--out")
      out_path = argv[i + 1];
  }
  if (cases_path.empty() || out_path.empty()) {
    std::cerr << "usage: image_loss_cases --cases DIR/cases.json --out RESULTS.json\n";
    return 2;
  }
  try {
    nlohmann::json results = nlohmann::json::array();
    for (const auto& c : rope_estimator_cpp::readLossCases(cases_path)) {
      const auto r = rope_estimator_cpp::ImageLoss(c.options).evaluate(c.rgb, c.points);
      nlohmann::json gradient = nlohmann::json::array();
      for (Eigen::Index i = 0; i < r.gradient.rows(); ++i)
        gradient.push_back({r.gradient(i, 0), r.gradient(i, 1)});
      results.push_back({{"image", c.image_path}, {"loss", r.loss}, {"gradient", gradient}});
    }
    std::ofstream(out_path) << results.dump(1);
  } catch (const std::exception& error) {
    std::cerr << "image_loss_cases: " << error.what() << "\n";
    return 1;
  }
  return 0;
}
