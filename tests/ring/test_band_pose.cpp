#include <gtest/gtest.h>

#include <random>

#include "ring/band_pose.h"

using namespace sf::ring;

// With exact edge ellipses the two-edge rule picks the true normal of oblique bands.
TEST(BandPose, TwoEdgesResolveTheAmbiguity) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 80);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> U(-1, 1), Z(40, 80);
  int decided = 0, right = 0, total = 0;
  for (int t = 0; t < 300; ++t) {
    const cv::Vec3d c(20 * U(rng), 12 * U(rng), Z(rng));
    const cv::Vec3d n = cv::normalize(cv::Vec3d(U(rng), U(rng), 0.5 * U(rng)));
    const double view = axisAngleDeg(n, cv::normalize(c));
    if (view < 25 || view > 80)
      continue;
    Ellipse e[2];
    ASSERT_TRUE(projectCircle(cam, c - 1.5 * n, n, 7.5, e[0]));
    ASSERT_TRUE(projectCircle(cam, c + 1.5 * n, n, 7.5, e[1]));
    CirclePose a[2], b[2];
    ASSERT_EQ(circlePosesFromEllipse(e[0], cam, 7.5, a), 2);
    ASSERT_EQ(circlePosesFromEllipse(e[1], cam, 7.5, b), 2);
    BandPose bp;
    ASSERT_TRUE(bandPoseFromEdges(a, b, 3.0, 25, 0.5, bp));
    ++total;
    EXPECT_LT(bp.consistency_deg, 1e-3);
    if (bp.cue == AmbiguityCue::BandEdges) {
      ++decided;
      if (axisAngleDeg(bp.normal, n) < 1e-4 && cv::norm(bp.center - c) < 1e-4)
        ++right;
    }
    EXPECT_NEAR(std::abs(bp.edge_offset[0] - bp.edge_offset[1]), 3.0, 1e-6);
  }
  ASSERT_GT(total, 50);
  EXPECT_EQ(right, decided);       // never a wrong decision
  EXPECT_GT(decided, 0.9 * total); // and nearly always a decision on exact data
}

TEST(BandPose, PriorAndChordChooseTheCloserSolution) {
  BandPose bp;
  bp.normal = cv::Vec3d(0, 0, 1);
  bp.alt_normal = cv::normalize(cv::Vec3d(0, 1, 1));
  bp.center = cv::Vec3d(0, 0, 50);
  bp.alt_center = cv::Vec3d(0, 0.1, 50);
  chooseByPrior(bp, cv::Vec3d(0, -0.8, -0.7), AmbiguityCue::PreviousFrame); // sign ignored
  EXPECT_NEAR(bp.normal[1], std::sqrt(0.5), 1e-12);
  EXPECT_EQ(bp.cue, AmbiguityCue::PreviousFrame);
  chooseByChord(bp, cv::Vec3d(0.05, 0, 1));
  EXPECT_EQ(bp.normal, cv::Vec3d(0, 0, 1));
  EXPECT_EQ(bp.cue, AmbiguityCue::Neighbours);
}
