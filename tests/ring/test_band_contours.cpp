#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "ring/band_contours.h"
#include "ring/green_mask.h"
#include "ring_scene.h"

using namespace sf::ring;

namespace {

ImageView viewOf(const cv::Mat &m) {
  return sftest::packedView(m, PixelLayout::RGB);
}

double distToEllipse(const Ellipse &e, const cv::Point2d &p) {
  return std::abs(orthogonalDistance(e, p));
}

} // namespace

TEST(BandContours, OneCandidatePerRingAndEdgesSplit) {
  sftest::SceneParams p;
  p.cam = sf::CameraModel::fromFov(1280, 720, 80);
  p.rings = sftest::armRings({-22, 4, 60}, {1, 0.05, 0.3}, 3, 18, 12, {0, 0.3, 1});
  std::vector<sftest::RingTruth> truth;
  const cv::Mat rgb = sftest::renderScene(p, &truth);
  cv::Mat mask;
  greenMask(viewOf(rgb), GreenThresholds(), cv::Rect(0, 0, rgb.cols, rgb.rows), 2, mask);
  std::vector<BandCandidate> c;
  BandRejects rej;
  findBandCandidates(mask, 2, {0, 0}, BandRules(), c, &rej);
  // A specular stripe can cut a band in two: every ring is covered, nothing else is found.
  ASSERT_GE(c.size(), 3u);
  ASSERT_LE(c.size(), 6u);
  std::vector<int> covered(truth.size(), 0);
  for (const auto &bc : c) {
    // Which ring? The one whose edge ellipses the points are near.
    int ring = -1;
    for (size_t r = 0; r < truth.size(); ++r)
      if (distToEllipse(truth[r].edges[0], bc.edge[0][bc.edge[0].size() / 2]) < 4 ||
          distToEllipse(truth[r].edges[1], bc.edge[0][bc.edge[0].size() / 2]) < 4)
        ring = static_cast<int>(r);
    ASSERT_GE(ring, 0);
    covered[ring]++;
    // Each part follows one edge: >= 60 % of its points within 2.5 px of that edge's ellipse
    // (coarse, integer contour; the rest is the band's short side at one end, which RANSAC
    // drops), and the two parts follow different edges.
    int which[2];
    for (int k = 0; k < 2; ++k) {
      ASSERT_GE(bc.edge[k].size(), 10u);
      int near[2] = {0, 0};
      for (const auto &pt : bc.edge[k])
        for (int e = 0; e < 2; ++e)
          if (distToEllipse(truth[ring].edges[e], pt) < 2.5)
            near[e]++;
      which[k] = near[0] >= near[1] ? 0 : 1;
      EXPECT_GE(near[which[k]], 0.60 * bc.edge[k].size()) << "ring " << ring << " part " << k;
    }
    EXPECT_NE(which[0], which[1]);
  }
  for (size_t r = 0; r < truth.size(); ++r)
    EXPECT_GE(covered[r], 1) << "ring " << r;
}

TEST(BandContours, RulesRejectBlobsSpecklesAndLines) {
  cv::Mat mask = cv::Mat::zeros(400, 600, CV_8UC1);
  cv::circle(mask, {100, 100}, 40, 255, -1);                   // a green blob
  cv::rectangle(mask, cv::Rect(300, 50, 2, 2), 255, -1);       // speckle
  cv::line(mask, {50, 300}, {550, 310}, 255, 1);               // 1-px line (2 px at full res)
  cv::rectangle(mask, cv::Rect(200, 150, 40, 30), 255, -1);    // a stubby green patch
  cv::ellipse(mask, {400, 250}, {80, 30}, 10, 0, 180, 255, 6); // a band arc: kept
  std::vector<BandCandidate> c;
  BandRejects rej;
  findBandCandidates(mask, 2, {0, 0}, BandRules(), c, &rej);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(rej.elongation, 2);
  EXPECT_EQ(rej.area, 1);
  EXPECT_EQ(rej.thickness, 1);
  EXPECT_NEAR(c[0].thickness, 12, 3); // 6 coarse px
  // Size limits.
  BandRules r;
  r.max_size = 200;
  findBandCandidates(mask, 2, {0, 0}, r, c, &rej);
  EXPECT_TRUE(c.empty());
}

TEST(BandContours, FullyVisibleRingGivesBothClosedEdges) {
  cv::Mat mask = cv::Mat::zeros(300, 300, CV_8UC1);
  cv::ellipse(mask, {150, 150}, {90, 60}, 30, 0, 360, 255, 8);
  std::vector<BandCandidate> c;
  findBandCandidates(mask, 1, {0, 0}, BandRules(), c);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_TRUE(c[0].closed[0]);
  EXPECT_TRUE(c[0].closed[1]);
}

// A crescent (a band seen end-on) whose dark far end has a gap in the mask: the gap is a hole of
// the region, but far smaller than an inner edge, so the crescent is still split into its outer
// and inner edge runs (it was taken for a fully visible ring, whose "outer edge" then ran round
// the whole crescent and no edge fit was accepted: benchmark rings at 95-104 mm missed).
TEST(BandContours, SmallHoleInACrescentIsNotAnInnerEdge) {
  cv::Mat mask = cv::Mat::zeros(300, 300, CV_8UC1);
  cv::ellipse(mask, {150, 150}, {110, 105}, 0, -60, 60, 255, 16);
  cv::rectangle(mask, cv::Rect(254, 146, 4, 6), 0, cv::FILLED); // the gap, inside the band
  std::vector<BandCandidate> c;
  findBandCandidates(mask, 1, {0, 0}, BandRules(), c);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_FALSE(c[0].closed[0]);
  EXPECT_FALSE(c[0].closed[1]);
  // Each run lies on its edge of the band: radius ~ 118 (outer) and ~ 102 (inner).
  const Ellipse outer{150.5, 150.5, 118, 113, 0}, inner{150.5, 150.5, 102, 97, 0};
  for (int k = 0; k < 2; ++k) {
    ASSERT_GE(c[0].edge[k].size(), 20u);
    int near = 0;
    const Ellipse &e = c[0].convex[k] ? outer : inner;
    for (const auto &p : c[0].edge[k])
      near += distToEllipse(e, p) < 2.5;
    EXPECT_GE(near, 0.8 * c[0].edge[k].size()) << "edge " << k;
  }
}

TEST(BandContours, SplitOfAStraightBandGivesItsLongSides) {
  std::vector<cv::Point2d> rect;
  for (int i = 0; i <= 100; ++i)
    rect.emplace_back(i, 0);
  for (int i = 1; i <= 10; ++i)
    rect.emplace_back(100, i);
  for (int i = 99; i >= 0; --i)
    rect.emplace_back(i, 10);
  for (int i = 9; i >= 1; --i)
    rect.emplace_back(0, i);
  std::vector<cv::Point2d> a, b;
  ASSERT_TRUE(splitConvexConcave(rect, 3, 3, a, b));
  // Each part is one long side.
  double ya = 0, yb = 0;
  for (const auto &p : a)
    ya += p.y / a.size();
  for (const auto &p : b)
    yb += p.y / b.size();
  EXPECT_NEAR(std::abs(ya - yb), 10, 1.5);
  std::vector<cv::Point2d> tiny = {{0, 0}, {1, 0}, {1, 1}};
  EXPECT_FALSE(splitConvexConcave(tiny, 3, 3, a, b));
}
