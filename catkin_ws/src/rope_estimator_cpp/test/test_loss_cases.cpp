// The C++ loss against the torch twin on the shared vectors (tests/data/image_loss_vectors),
// and against finite differences there.
#include <gtest/gtest.h>

#include "rope_estimator_cpp/loss_cases.h"

namespace rope_estimator_cpp {
namespace {

TEST(LossCasesTest, CppAgreesWithTheTorchTwinAndWithFiniteDifferences) {
  const auto cases = readLossCases(LOSS_CASES_JSON);
  ASSERT_GE(cases.size(), 4u);
  for (const LossCase& c : cases) {
    const ImageLoss loss(c.options);
    const ImageLossResult r = loss.evaluate(c.rgb, c.points);
    EXPECT_NEAR(r.loss, c.torch_loss, 1e-4 * std::abs(c.torch_loss)) << c.image_path;
    const double scale = c.torch_gradient.cwiseAbs().maxCoeff();
    EXPECT_LE((r.gradient - c.torch_gradient).norm(), 1e-4 * c.torch_gradient.norm())
        << c.image_path;
    EXPECT_LE((r.gradient - c.torch_gradient).cwiseAbs().maxCoeff(), 1e-4 * scale) << c.image_path;
    if (c.options.clip_occlusion) continue;  // the clipped gradient is not the loss's gradient
    const double h = 1e-5;
    for (int i : {3, 32, 61}) {
      for (int a = 0; a < 2; ++a) {
        PixelPoints plus = c.points, minus = c.points;
        plus(i, a) += h;
        minus(i, a) -= h;
        const double numeric = (loss.evaluateWithModel(c.rgb, plus, r.model).loss -
                                loss.evaluateWithModel(c.rgb, minus, r.model).loss) /
                               (2 * h);
        EXPECT_NEAR(r.gradient(i, a), numeric, 1e-4 * std::max(1.0, std::abs(numeric)))
            << c.image_path;
      }
    }
  }
}

TEST(LossCasesTest, AMissingFileIsAClearError) {
  EXPECT_THROW(readLossCases("/no/such/cases.json"), std::runtime_error);
}

}  // namespace
}  // namespace rope_estimator_cpp
