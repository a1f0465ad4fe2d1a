// contact_sheet: renders a grid of the simulator's camera views into one PNG: plain-domain and
// real-domain top-down images of random ropes, the arm occluding the rope after IK to a rope
// node, and the perspective camera.
//   rosrun panda_bullet_sim contact_sheet --out FILE.png [--seed S] [--params FILE]
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "panda_bullet_sim/camera_renderer.h"
#include "panda_bullet_sim/rope_world.h"
#include "panda_bullet_sim/sim_config.h"

using namespace panda_bullet_sim;

int main(int argc, char** argv) {
  std::string out, params_file;
  unsigned long seed = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const std::string value = i + 1 < argc ? argv[i + 1] : "";
    if (arg == "--out")
      out = value, ++i;
    else if (arg == "--seed")
      seed = std::stoul(value), ++i;
    else if (arg == "--params")
      params_file = value, ++i;
    else {
      std::cerr << "contact_sheet: unknown argument " << arg
                << "\nusage: contact_sheet --out FILE.png [--seed S] [--params FILE]\n";
      return 2;
    }
  }
  if (out.empty()) {
    std::cerr << "contact_sheet: --out FILE.png is required\n";
    return 2;
  }
  try {
    const RopeParams params = loadRopeParams(params_file);
    const PandaKinematics kinematics(defaultBaseInTable());
    const rope_common::TopDownCamera topdown(params.workspace_m);
    const CameraRenderer renderer(topdown, params.radius_m, kinematics);
    const PerspectiveCamera perspective = defaultPerspectiveCamera();
    std::mt19937_64 rng(seed);
    RopeWorld world(params);
    std::vector<cv::Mat> tiles;
    auto label = [](cv::Mat image, const std::string& text) {
      cv::Mat bgr;
      cv::cvtColor(image, bgr, cv::COLOR_RGB2BGR);
      cv::putText(bgr, text, cv::Point(6, 16), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0),
                  3);
      cv::putText(bgr, text, cv::Point(6, 16), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                  cv::Scalar(255, 255, 255), 1);
      return bgr;
    };
    const JointVector ready = PandaLimits::ready();
    for (int k = 0; k < 4; ++k) {
      world.resetRandom(rng);
      tiles.push_back(label(
          renderer.renderTopDown(world.nodePositions(), Appearance::plain(), ready, rng), "plain"));
    }
    for (int k = 0; k < 7; ++k) {
      world.resetRandom(rng);
      Appearance look = Appearance::randomReal(rng, params.workspace_m);
      look.draw_arm = k >= 3;
      // The arm above a rope node it can reach, 5 cm over the table.
      JointVector q = ready;
      const auto state = world.state();
      for (int node = 32, tries = 0; tries < 65 && look.draw_arm; ++tries, node = (node + 7) % 65) {
        try {
          q = kinematics.inverseTopDownInTable({state(node, 0), state(node, 1), 0.05}, 0.0);
          break;
        } catch (const panda_model::UnreachableError&) {
        }
      }
      tiles.push_back(label(renderer.renderTopDown(world.nodePositions(), look, q, rng),
                            look.draw_arm ? "real + arm" : "real"));
    }
    world.resetRandom(rng);
    Appearance look = Appearance::randomReal(rng, params.workspace_m);
    look.draw_arm = true;
    cv::Mat wide = renderer.renderPerspective(world.nodePositions(), look, ready, perspective, rng);
    cv::Mat plain_wide = renderer.renderPerspective(world.nodePositions(), Appearance::plain(),
                                                    ready, perspective, rng);
    // Grid: 4 columns of 224 x 224, then the two perspective views side by side (scaled).
    const int tile = topdown.sizePx();
    cv::Mat sheet(3 * tile + tile * 3 / 2 + 4, 4 * tile, CV_8UC3, cv::Scalar(40, 40, 40));
    for (std::size_t i = 0; i < tiles.size(); ++i)
      tiles[i].copyTo(sheet(
          cv::Rect(static_cast<int>(i % 4) * tile, static_cast<int>(i / 4) * tile, tile, tile)));
    cv::Mat a, b;
    cv::resize(label(plain_wide, "perspective, plain"), a, cv::Size(2 * tile, tile * 3 / 2));
    cv::resize(label(wide, "perspective, real + arm"), b, cv::Size(2 * tile, tile * 3 / 2));
    a.copyTo(sheet(cv::Rect(0, 3 * tile + 4, 2 * tile, tile * 3 / 2)));
    b.copyTo(sheet(cv::Rect(2 * tile, 3 * tile + 4, 2 * tile, tile * 3 / 2)));
    if (!cv::imwrite(out, sheet)) throw std::runtime_error("cannot write " + out);
    std::cout << "wrote " << out << "\n";
  } catch (const std::exception& error) {
    std::cerr << "contact_sheet: " << error.what() << "\n";
    return 1;
  }
  return 0;
}
