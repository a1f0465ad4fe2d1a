// Tests of rope_estimator_cpp/rope_refiner.h on synthetic images.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>

#include <gtest/gtest.h>

#include "rope_estimator_cpp/rope_refiner.h"
#include "synthetic_rope.h"

namespace rope_estimator_cpp {
namespace {

double meanError(const PixelPoints& a, const PixelPoints& b) {
  return (a - b).rowwise().norm().mean();
}

// Mean distance from each point of `a` to the polyline `b` (how far off the rope, not along it).
double meanDistanceToPolyline(const PixelPoints& a, const PixelPoints& b) {
  return distancesToPolyline(a, b).mean();
}

TEST(RopeRefinerTest, PullsAnOffsetEstimateOntoTheRope) {
  const PixelPoints truth = wavyRope(224);
  const cv::Mat image = drawRope(truth, 224, cv::Scalar(220, 30, 30), cv::Scalar(250, 250, 250));
  PixelPoints initial = truth;
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> jitter(-1.0, 1.0);
  for (int i = 0; i < 65; ++i)
    initial.row(i) += Eigen::RowVector2d(2.5 + jitter(rng), -2.5 + jitter(rng));
  const RopeRefiner refiner;
  const RopeRefinerResult result = refiner.refine(image, initial);
  EXPECT_GT(meanError(initial, truth), 3.0);
  std::cerr << "initially " << meanError(initial, truth) << " px, off the rope "
            << meanDistanceToPolyline(initial, truth) << " px\n";
  std::cerr << "mean error " << meanError(result.points, truth) << " px, off the rope "
            << meanDistanceToPolyline(result.points, truth) << " px, ends "
            << (result.points.row(0) - truth.row(0)).norm() << " "
            << (result.points.row(64) - truth.row(64)).norm() << ", " << result.iterations
            << " iterations\n";
  // Across the rope the image decides (sub-pixel on a 4 px wide rope); along it only the ends and
  // the equal spacing do, so the per-point error falls less.
  EXPECT_LT(meanDistanceToPolyline(result.points, truth), 1.0);
  EXPECT_LT(meanDistanceToPolyline(result.points, truth),
            0.5 * meanDistanceToPolyline(initial, truth));
  EXPECT_LT(meanError(result.points, truth), 0.75 * meanError(initial, truth));
  EXPECT_LT((result.points.row(0) - truth.row(0)).norm(), 2.0);
  EXPECT_LT((result.points.row(64) - truth.row(64)).norm(), 2.0);
  // The point stage lowered its loss (the rigid stage's losses, first, use a wider render).
  EXPECT_LT(result.loss.back(), result.loss[result.rigid_iterations]);
  ASSERT_EQ(result.confidence.size(), 65);
  EXPECT_GT(result.confidence.mean(), 0.5);
}

TEST(RopeRefinerTest, AHeldColourModelRefinesAsWellAsOneFittedEveryStep) {
  // model_refresh 8 (the default: a fit every 8 evaluations, held in between) against 1 (a fit
  // at every evaluation) on a noisy rope started 2-3 px off: both land on the rope.
  const PixelPoints truth = wavyRope(224);
  cv::Mat image = drawRope(truth, 224, cv::Scalar(220, 30, 30), cv::Scalar(250, 250, 250));
  cv::Mat noise(image.size(), CV_8UC3);
  cv::randu(noise, 0, 40);
  image += noise;
  PixelPoints initial = truth;
  initial.col(0).array() += 2.0;
  initial.col(1).array() -= 2.0;
  RopeRefinerOptions every;
  every.model_refresh = 1;
  const RopeRefinerResult fitted = RopeRefiner(every).refine(image, initial);
  const RopeRefinerResult held = RopeRefiner().refine(image, initial);
  std::cerr << "off the rope: fitted every step " << meanDistanceToPolyline(fitted.points, truth)
            << " px, held " << meanDistanceToPolyline(held.points, truth) << " px\n";
  EXPECT_LT(meanDistanceToPolyline(fitted.points, truth), 1.0);
  EXPECT_LT(meanDistanceToPolyline(held.points, truth), 1.0);
  EXPECT_LT(meanDistanceToPolyline(held.points, truth),
            1.5 * meanDistanceToPolyline(fitted.points, truth) + 0.1);
  RopeRefinerOptions bad;
  bad.model_refresh = 0;
  EXPECT_THROW(RopeRefiner{bad}, std::invalid_argument);
}

TEST(RopeRefinerTest, RigidStageRemovesAShiftAlongTheRope) {
  // The whole rope moved 3 px and turned 3 degrees about its centroid: per-point steps alone put
  // it back on the rope but leave it shifted along itself; the rigid stage takes the motion out.
  const PixelPoints truth = wavyRope(224);
  const cv::Mat image = drawRope(truth, 224, cv::Scalar(220, 30, 30), cv::Scalar(250, 250, 250));
  const Eigen::RowVector2d c = truth.colwise().mean();
  const double angle = 3.0 * M_PI / 180.0;
  Eigen::Matrix2d rotation;
  rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  const PixelPoints initial =
      ((truth.rowwise() - c) * rotation.transpose()).rowwise() + (c + Eigen::RowVector2d(2.4, 1.8));
  RopeRefinerOptions points_only;
  points_only.rigid_iterations = 0;
  RopeRefinerOptions rigid_only;
  rigid_only.max_iterations = 1;
  const PixelPoints after_points = RopeRefiner(points_only).refine(image, initial).points;
  const RopeRefinerResult rigid = RopeRefiner(rigid_only).refine(image, initial);
  const PixelPoints both = RopeRefiner().refine(image, initial).points;
  std::cerr << "initially " << meanError(initial, truth) << " px; points only "
            << meanError(after_points, truth) << ", rigid stage " << meanError(rigid.points, truth)
            << " (" << rigid.rigid_iterations << " steps), both " << meanError(both, truth) << "\n";
  EXPECT_GT(meanError(initial, truth), 3.0);
  EXPECT_LT(meanError(rigid.points, truth), 0.5);
  EXPECT_LT(meanError(rigid.points, truth), 0.5 * meanError(after_points, truth));
  EXPECT_LT(meanError(both, truth), 1.0);
  // Both stages' losses are reported, the rigid stage's first (12 evaluations, then the one of
  // the single point iteration).
  EXPECT_EQ(rigid.rigid_iterations, 12);
  EXPECT_EQ(static_cast<int>(rigid.loss.size()), 13);
}

TEST(RopeRefinerTest, HoldsAnOccludedStretchWhereItWas) {
  const PixelPoints truth = wavyRope(224);
  cv::Mat image = drawRope(truth, 224, cv::Scalar(220, 30, 30), cv::Scalar(250, 250, 250));
  cv::rectangle(image, cv::Point(static_cast<int>(truth(28, 0)), 0),
                cv::Point(static_cast<int>(truth(36, 0)), 223), cv::Scalar(250, 250, 250),
                cv::FILLED);
  const RopeRefinerResult result = RopeRefiner().refine(image, truth);
  // Started on the truth: the hidden points stay (the regulariser holds them), none is pushed off.
  for (int i = 30; i <= 34; ++i) EXPECT_LT((result.points.row(i) - truth.row(i)).norm(), 1.5) << i;
  EXPECT_LT(result.confidence.segment(30, 5).mean(), 0.5);  // and they are marked as unseen
}

// The truth's points moved `shift` px of arc length along the rope (past its end, straight on):
// the chain as long as the rope and on it but for the overhanging end, each point where another
// one belongs.
PixelPoints slidOnRope(const PixelPoints& truth, double shift) {
  PixelPoints out(truth.rows(), 2);
  const double spacing = (truth.row(1) - truth.row(0)).norm();
  for (Eigen::Index i = 0; i < truth.rows(); ++i) {
    const double u = i + shift / spacing;
    const Eigen::Index j =
        std::clamp<Eigen::Index>(static_cast<Eigen::Index>(std::floor(u)), 0, truth.rows() - 2);
    out.row(i) = truth.row(j) + (u - j) * (truth.row(j + 1) - truth.row(j));
  }
  return out;
}

TEST(RopeRefinerTest, SlideStageRemovesAShiftAlongACurvedRope) {
  // A wavy rope with its points slid 9 px along it: the chain lies on the rope but for one end,
  // so neither the rigid stage nor the point steps move it lengthwise.
  const PixelPoints truth = wavyRope(224, 0.7);
  const cv::Mat image = drawRope(truth, 224, cv::Scalar(220, 30, 30), cv::Scalar(250, 250, 250));
  for (const double shift : {9.0, -9.0}) {
    const PixelPoints initial = slidOnRope(truth, shift);
    RopeRefinerOptions with_slide;
    with_slide.slide_px = 15.0;
    const RopeRefinerResult slid = RopeRefiner(with_slide).refine(image, initial);
    const PixelPoints without = RopeRefiner().refine(image, initial).points;
    std::cerr << "slid " << shift << " px: " << meanError(initial, truth)
              << " px off; without the slide stage " << meanError(without, truth) << ", with it "
              << meanError(slid.points, truth) << " (shift " << slid.slide_px << " px)\n";
    EXPECT_GT(meanError(initial, truth), 6.0);
    EXPECT_GT(meanError(without, truth), 3.0);
    EXPECT_LT(meanError(slid.points, truth), 1.5);
    EXPECT_NEAR(slid.slide_px, -shift, 3.0);
  }
  RopeRefinerOptions bad;
  bad.slide_step_px = 0.0;
  EXPECT_THROW(RopeRefiner{bad}, std::invalid_argument);
}

TEST(RopeRefinerTest, RefineCandidatesKeepsTheStartTheImageExplains) {
  const PixelPoints truth = wavyRope(224);
  const cv::Mat image = drawRope(truth, 224, cv::Scalar(220, 30, 30), cv::Scalar(250, 250, 250));
  PixelPoints near = truth, off = truth;
  near.rowwise() += Eigen::RowVector2d(2.0, -2.0);
  off.rowwise() += Eigen::RowVector2d(0.0, 40.0);  // wholly beside the rope, on the table
  const RopeRefiner refiner;
  for (const bool near_first : {true, false}) {
    const std::vector<PixelPoints> starts =
        near_first ? std::vector<PixelPoints>{near, off} : std::vector<PixelPoints>{off, near};
    const CandidateRefinement choice = refiner.refineCandidates(image, starts);
    ASSERT_EQ(choice.results.size(), 2U);
    ASSERT_EQ(choice.score.size(), 2U);
    EXPECT_EQ(choice.best, near_first ? 0 : 1);
    EXPECT_LT(choice.score[choice.best], choice.score[1 - choice.best]);
    EXPECT_LT(meanError(choice.results[choice.best].points, truth), 1.5);
    EXPECT_GT(meanError(choice.results[1 - choice.best].points, truth), 10.0);
  }
  // The cross score itself: the truth beats the same rope moved off it, whichever comes first.
  const std::vector<double> score = refiner.crossScore(image, {off, truth});
  EXPECT_LT(score[1], score[0]);
  EXPECT_THROW(refiner.refineCandidates(image, {}), std::invalid_argument);
  PixelPoints bad = truth;
  bad(3, 1) = NAN;
  EXPECT_THROW(refiner.crossScore(image, {truth, bad}), std::invalid_argument);
}

}  // namespace
}  // namespace rope_estimator_cpp
