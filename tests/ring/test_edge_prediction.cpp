// The temporal start of an edge fit (edge_prediction.h): last frame's edge ellipse moved onto
// this frame's coarse contour points. The points imitate the detector's contours: half-
// resolution mask boundaries, i.e. integer coordinates on a 2-px grid, plus noise.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ring/edge_prediction.h"

using namespace sf::ring;

namespace {

Ellipse ellipseAt(double cx, double cy, double a, double b, double theta) {
  Ellipse e;
  e.cx = cx;
  e.cy = cy;
  e.a = a;
  e.b = b;
  e.theta = theta;
  return e;
}

// Contour-like points of e over phases [phi0, phi1]: 2-px grid, 0.3 px noise before rounding.
std::vector<cv::Point2d> contourOf(const Ellipse &e, double phi0, double phi1, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, 0.3);
  std::vector<cv::Point2d> pts;
  const int n = 400;
  for (int i = 0; i < n; ++i) {
    const cv::Point2d p = e.point(phi0 + (phi1 - phi0) * i / (n - 1));
    pts.emplace_back(2 * std::round((p.x + noise(rng)) / 2),
                     2 * std::round((p.y + noise(rng)) / 2));
  }
  return pts;
}

} // namespace

TEST(EdgePrediction, RecoversTheMotionOfAHalfArc) {
  const Ellipse last = ellipseAt(400, 300, 120, 45, 0.4);
  const cv::Point2d motions[] = {{0, 0}, {3.2, -2.1}, {-7.5, 4.0}, {0.4, 9.0}};
  for (const cv::Point2d &m : motions) {
    Ellipse now = last;
    now.cx += m.x;
    now.cy += m.y;
    const auto pts = contourOf(now, 0.2, 0.2 + CV_PI, 7);
    cv::Point2d d;
    const double ratio = alignEllipseShift(last, pts, EdgePredictionParams(), d);
    // The grid (2 px) and the noise leave a fraction of a pixel; the sub-pixel search that
    // follows has +-3 px of window, so 0.5 px is ample.
    EXPECT_NEAR(d.x, m.x, 0.5) << m;
    EXPECT_NEAR(d.y, m.y, 0.5) << m;
    EXPECT_GT(ratio, 0.95) << m;
  }
}

TEST(EdgePrediction, PicksTheEdgeThatExplainsThePoints) {
  // The two edges of a band seen from the side: same shape, 40 px apart along the minor axis.
  const Ellipse base = ellipseAt(500, 400, 150, 50, 0.0), tip = ellipseAt(500, 440, 150, 50, 0.0);
  const std::vector<Ellipse> last = {base, tip};
  Ellipse tipNow = tip;
  tipNow.cx += 2.5;
  tipNow.cy -= 1.5;
  const auto pts = contourOf(tipNow, 0.1, CV_PI - 0.1, 3);
  EdgePrediction pr;
  ASSERT_TRUE(predictEdge(last, pts, EdgePredictionParams(), pr));
  EXPECT_EQ(pr.index, 1);
  EXPECT_NEAR(pr.ellipse.cx, tipNow.cx, 0.5);
  EXPECT_NEAR(pr.ellipse.cy, tipNow.cy, 0.5);
}

TEST(EdgePrediction, RefusesAmbiguousAndUnexplainedPoints) {
  const EdgePredictionParams P;
  EdgePrediction pr;
  // Two near-concentric predictions 1 px apart in size (a near-frontal band's edges): both
  // explain the points, so neither is taken (RANSAC decides).
  const Ellipse outer = ellipseAt(600, 500, 100, 96, 0.2), inner = ellipseAt(600, 500, 99, 95, 0.2);
  EXPECT_FALSE(predictEdge({outer, inner}, contourOf(outer, 0, 2 * CV_PI, 5), P, pr));
  EXPECT_EQ(pr.index, -1);
  // Motion beyond max_shift_px.
  Ellipse far = outer;
  far.cx += 3 * P.max_shift_px;
  EXPECT_FALSE(predictEdge({outer}, contourOf(far, 0, CV_PI, 5), P, pr));
  // A different shape where the prediction was (an ellipse twice as large).
  const Ellipse big = ellipseAt(600, 500, 200, 150, 0.2);
  EXPECT_FALSE(predictEdge({outer}, contourOf(big, 0, CV_PI, 5), P, pr));
  // A straight line through the prediction's area.
  std::vector<cv::Point2d> line;
  for (int i = 0; i < 200; ++i)
    line.emplace_back(500 + i, 500);
  EXPECT_FALSE(predictEdge({outer}, line, P, pr));
  // Degenerate input: nothing predicted, too few points, an invalid ellipse.
  EXPECT_FALSE(predictEdge({}, contourOf(outer, 0, CV_PI, 5), P, pr));
  EXPECT_FALSE(predictEdge({outer}, {{600, 404}, {604, 404}}, P, pr));
  EXPECT_FALSE(predictEdge({Ellipse()}, contourOf(outer, 0, CV_PI, 5), P, pr));
  cv::Point2d d;
  EXPECT_EQ(alignEllipseShift(Ellipse(), line, P, d), 0.0);
  EXPECT_EQ(alignEllipseShift(outer, {}, P, d), 0.0);
}
