// Tests of rope_estimator_cpp/image_loss.h: gradients against finite differences (both losses),
// the sign of the force, the occlusion clipping, bad input.
#include <random>

#include <gtest/gtest.h>

#include "rope_estimator_cpp/image_loss.h"
#include "synthetic_rope.h"

namespace rope_estimator_cpp {
namespace {

const cv::Scalar kRed(220, 30, 30), kWhite(250, 250, 250);

void expectGradientMatchesFiniteDifferences(LossKind kind) {
  ImageLossOptions options;
  options.kind = kind;
  options.clip_occlusion = false;  // the clipped gradient is not the loss's gradient
  options.sigma_px = 2.5;
  const ImageLoss loss(options);
  const PixelPoints truth = wavyRope(96);
  cv::Mat image = drawRope(truth, 96, kRed, kWhite);
  cv::Mat noise(image.size(), CV_8UC3);
  cv::randu(noise, 0, 20);
  image += noise;
  PixelPoints points = truth;
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> jitter(-1.5, 1.5);
  for (int i = 0; i < 65; ++i) points.row(i) += Eigen::RowVector2d(jitter(rng), jitter(rng));
  const ImageLossResult at = loss.evaluate(image, points);
  const double h = 1e-5;
  for (int i : {0, 7, 32, 50, 64}) {
    for (int c = 0; c < 2; ++c) {
      PixelPoints plus = points, minus = points;
      plus(i, c) += h;
      minus(i, c) -= h;
      const double numeric = (loss.evaluateWithModel(image, plus, at.model).loss -
                              loss.evaluateWithModel(image, minus, at.model).loss) /
                             (2 * h);
      EXPECT_NEAR(at.gradient(i, c), numeric, 1e-4 * std::max(1.0, std::abs(numeric)))
          << "point " << i << " axis " << c;
    }
  }
}

TEST(ImageLossTest, GmmGradientMatchesFiniteDifferences) {
  expectGradientMatchesFiniteDifferences(LossKind::kGmm);
}
TEST(ImageLossTest, L2GradientMatchesFiniteDifferences) {
  expectGradientMatchesFiniteDifferences(LossKind::kL2);
}

TEST(ImageLossTest, TheTruthScoresBestAndAnOffsetRopeIsPulledBack) {
  const ImageLoss loss;
  const PixelPoints truth = wavyRope(128);
  const cv::Mat image = drawRope(truth, 128, kRed, kWhite);
  PixelPoints shifted = truth;
  shifted.col(1).array() += 2.0;  // 2 px down
  const ImageLossResult at_truth = loss.evaluate(image, truth);
  const ImageLossResult at_shift = loss.evaluate(image, shifted);
  EXPECT_LT(at_truth.loss, at_shift.loss);
  EXPECT_LT(at_truth.loss, 0.0);  // better than no rope at all
  // Descent (minus the gradient) moves the points up, toward the rope.
  EXPECT_LT(-at_shift.gradient.col(1).sum(), 0.0);
}

TEST(ImageLossTest, OccludedPixelsExertNoForceWhenClipped) {
  const PixelPoints truth = wavyRope(128);
  cv::Mat image = drawRope(truth, 128, kRed, kWhite);
  // A white occluder over points 20..40 of the rope.
  const double u0 = truth(20, 0), u1 = truth(40, 0);
  cv::rectangle(image, cv::Point(static_cast<int>(u0), 0), cv::Point(static_cast<int>(u1), 127),
                kWhite, cv::FILLED);
  ImageLossOptions clipped, unclipped;
  unclipped.clip_occlusion = false;
  const ImageLossResult a = ImageLoss(clipped).evaluate(image, truth);
  const ImageLossResult b = ImageLoss(unclipped).evaluate(image, truth);
  double clipped_force = 0.0, unclipped_force = 0.0;
  for (int i = 24; i <= 36; ++i) {  // well inside the occluder
    clipped_force += a.gradient.row(i).norm();
    unclipped_force += b.gradient.row(i).norm();
  }
  EXPECT_LT(clipped_force, 1e-9);
  EXPECT_GT(unclipped_force, 1.0);
  // The visible part still attracts: shifted 2 px down, it is pulled back up (descent lowers v).
  PixelPoints shifted = truth;
  shifted.col(1).array() += 2.0;
  EXPECT_GT(ImageLoss(clipped).evaluate(image, shifted).gradient.col(1).head(16).sum(), 0.0);
}

TEST(ImageLossTest, BadInputIsRejected) {
  const ImageLoss loss;
  const PixelPoints rope = wavyRope(64);
  EXPECT_THROW(loss.evaluate(cv::Mat(64, 64, CV_8UC1, cv::Scalar(0)), rope), std::invalid_argument);
  PixelPoints far = rope;
  far.array() += 1000.0;
  EXPECT_THROW(loss.evaluate(cv::Mat(64, 64, CV_8UC3, kWhite), far), std::invalid_argument);
}

TEST(ImageLossTest, TheLighterClusterIsTheRope) {
  // A thin rope and an estimate 5 px beside it: the render covers mostly table and EM comes out
  // the wrong way round (the "rope" cluster white, 70 % of the band); with rope_is_minority the
  // rope cluster is the lighter one, the rope's colour.
  const PixelPoints truth = wavyRope(224);
  const cv::Mat image = drawRope(truth, 224, kRed, kWhite, 2);
  PixelPoints beside = truth;
  beside.col(1).array() += 5.0;
  ImageLossOptions options;
  options.radius_sigmas = 4.0;
  const ImageLossResult result = ImageLoss(options).evaluate(image, beside);
  EXPECT_LT(result.model.rope().weight, result.model.background().weight);
  EXPECT_GT(result.model.rope().mean.x() - result.model.rope().mean.y(), 0.3);  // red, not white
  options.rope_is_minority = false;
  const ImageLossResult raw = ImageLoss(options).evaluate(image, beside);
  std::cerr << "without the rule: rope cluster weight " << raw.model.rope().weight << ", mean "
            << raw.model.rope().mean.transpose() << "\n";
  ASSERT_GT(raw.model.rope().weight, raw.model.background().weight);  // flipped without the rule
  EXPECT_NEAR(result.model.rope().weight, raw.model.background().weight, 1e-12);
  // Set right, the truth scores better than the estimate beside the rope.
  const double truth_loss = ImageLoss(options).evaluate(image, truth).loss;
  options.rope_is_minority = true;
  EXPECT_LT(ImageLoss(options).evaluate(image, truth).loss, result.loss);
  std::cerr << "loss beside the rope " << raw.loss << " (flipped), " << result.loss
            << " (set right); on the rope " << truth_loss << "\n";
}

TEST(ImageLossTest, CachedTargetsGiveTheSameLossAndGradient) {
  // A held model's per-pixel targets, computed once and reused while the rope moves, give what
  // the uncached evaluation gives at every state (GMM, clipped and not).
  const PixelPoints truth = wavyRope(128);
  cv::Mat image = drawRope(truth, 128, kRed, kWhite);
  cv::Mat noise(image.size(), CV_8UC3);
  cv::randu(noise, 0, 30);
  image += noise;
  for (const bool clip : {false, true}) {
    ImageLossOptions options;
    options.clip_occlusion = clip;
    options.radius_sigmas = 3.0;
    const ImageLoss loss(options);
    const TwoClusterColorModel model = loss.fitModel(image, truth);
    EXPECT_NEAR(model.rope().mean.x(), loss.evaluate(image, truth).model.rope().mean.x(), 1e-12);
    TargetCache cache;
    for (const double shift : {0.0, 1.5, -2.0, 0.7}) {
      PixelPoints moved = truth;
      moved.col(1).array() += shift;
      const ImageLossResult plain = loss.evaluateWithModel(image, moved, model);
      const ImageLossResult cached = loss.evaluateWithModel(image, moved, model, &cache);
      EXPECT_NEAR(cached.loss, plain.loss, 1e-9 * std::abs(plain.loss)) << "shift " << shift;
      EXPECT_LT((cached.gradient - plain.gradient).cwiseAbs().maxCoeff(),
                1e-9 * std::max(1.0, plain.gradient.cwiseAbs().maxCoeff()))
          << "shift " << shift;
    }
  }
  // A cache of another size is reset, not read out of bounds.
  TargetCache cache;
  cache.reset(8, 8);
  const ImageLoss loss;
  const TwoClusterColorModel model = loss.fitModel(image, truth);
  EXPECT_NEAR(loss.evaluateWithModel(image, truth, model, &cache).loss,
              loss.evaluateWithModel(image, truth, model).loss,
              1e-9 * std::abs(loss.evaluate(image, truth).loss));
  EXPECT_TRUE(cache.matches(128, 128));
}

}  // namespace
}  // namespace rope_estimator_cpp
