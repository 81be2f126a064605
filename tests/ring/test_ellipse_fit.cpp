#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "ring/ellipse.h"
#include "ring/ellipse_fit.h"

using namespace sf::ring;

namespace {

Ellipse E(double cx, double cy, double a, double b, double th) {
  Ellipse e;
  e.cx = cx;
  e.cy = cy;
  e.a = a;
  e.b = b;
  e.theta = th;
  return e;
}

std::vector<cv::Point2d> arc(const Ellipse &e, double phi0, double span, int n, double sigma,
                             std::mt19937 &rng) {
  std::normal_distribution<double> N(0, sigma);
  std::vector<cv::Point2d> p;
  for (int i = 0; i < n; ++i) {
    const double phi = phi0 + span * i / (n - 1);
    const cv::Point2d q = e.point(phi), nn = e.normal(phi);
    p.push_back(q + nn * (sigma > 0 ? N(rng) : 0.0));
  }
  return p;
}

double angDiff(double a, double b) {
  return std::abs(std::remainder(a - b, CV_PI));
}

} // namespace

TEST(Ellipse, ConicRoundTripAndDistance) {
  const Ellipse e = E(412.3, 255.1, 87.5, 33.2, 0.7);
  Ellipse f;
  ASSERT_TRUE(conicToEllipse(e.conic(), f));
  EXPECT_NEAR(f.cx, e.cx, 1e-9);
  EXPECT_NEAR(f.cy, e.cy, 1e-9);
  EXPECT_NEAR(f.a, e.a, 1e-9);
  EXPECT_NEAR(f.b, e.b, 1e-9);
  EXPECT_NEAR(angDiff(f.theta, e.theta), 0, 1e-9);
  // Orthogonal distance against a brute-force search over the curve.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-150, 150);
  for (int k = 0; k < 60; ++k) {
    const cv::Point2d p(e.cx + U(rng), e.cy + U(rng));
    double best = 1e9;
    for (int i = 0; i < 100000; ++i)
      best = std::min(best, cv::norm(p - e.point(2 * CV_PI * i / 100000)));
    EXPECT_NEAR(std::abs(orthogonalDistance(e, p)), best, 2e-3);
  }
  // Not an ellipse: a hyperbola and a parabola.
  EXPECT_FALSE(conicToEllipse({1, 0, -1, 0, 0, -1}, f));
  EXPECT_FALSE(conicToEllipse({1, 0, 0, 0, -1, 0}, f));
}

// Exact on short noise-free arcs, where OpenCV 4.6's fitEllipseDirect is off by pixels.
TEST(EllipseFit, TaubinExactOnShortArcs) {
  std::mt19937 rng(1);
  const Ellipse e = E(500, 400, 60, 40, 0.4);
  for (double span_deg : {360.0, 180.0, 120.0, 90.0}) {
    const auto pts =
        arc(e, 0.3, span_deg * CV_PI / 180, static_cast<int>(314 * span_deg / 360), 0, rng);
    Ellipse f;
    ASSERT_TRUE(fitEllipseTaubin(pts, f)) << span_deg;
    EXPECT_NEAR(f.cx, e.cx, 1e-5) << span_deg;
    EXPECT_NEAR(f.cy, e.cy, 1e-5) << span_deg;
    EXPECT_NEAR(f.a, e.a, 1e-5) << span_deg;
    EXPECT_NEAR(f.b, e.b, 1e-5) << span_deg;
  }
}

TEST(EllipseFit, DegenerateInputIsRejected) {
  Ellipse f;
  std::vector<cv::Point2d> line;
  for (int i = 0; i < 50; ++i)
    line.emplace_back(i, 2 * i + 1);
  EXPECT_FALSE(fitEllipseTaubin(line, f));
  std::vector<cv::Point2d> same(20, cv::Point2d(3, 4));
  EXPECT_FALSE(fitEllipseTaubin(same, f));
  std::vector<cv::Point2d> few = {{0, 0}, {1, 0}, {0, 1}};
  EXPECT_FALSE(fitEllipseTaubin(few, f));
  RansacResult rr;
  std::mt19937 rng(1);
  EXPECT_FALSE(ransacEllipse(line, RansacParams(), rng, rr));
  GeometricResult gr;
  EXPECT_FALSE(refineEllipseGeometric(few, E(0, 0, 1, 1, 0), GeometricParams(), gr));
}

// RANSAC with the default 10 % samples finds the arc despite a contiguous run of outliers
// (a band corner) and scattered ones (highlights).
TEST(EllipseFit, RansacRejectsOutliers) {
  std::mt19937 rng(7);
  const Ellipse e = E(300, 200, 120, 45, -0.3);
  int good = 0;
  for (int trial = 0; trial < 50; ++trial) {
    auto pts = arc(e, -0.2, CV_PI, 300, 0.7, rng);
    // 15 % corner: a straight run leaving the arc at the end.
    const cv::Point2d end = pts.back(), t = -e.normal(CV_PI - 0.2);
    for (int i = 0; i < 45; ++i)
      pts.push_back(end + t * (i * 0.9) + cv::Point2d(0.3 * i, 0));
    std::uniform_real_distribution<double> U(-40, 40);
    for (int i = 0; i < 15; ++i) { // 5 % scattered
      const size_t k = rng() % 300;
      pts[k] += cv::Point2d(U(rng), U(rng));
    }
    RansacResult r;
    ASSERT_TRUE(ransacEllipse(pts, RansacParams(), rng, r));
    EXPECT_EQ(r.hypotheses, 64);
    // The corner run is excluded (>= 90 % of it), and the fit is close enough to seed the
    // sub-pixel edge search (+-3 px window): sigma 0.7 px on a half arc of this eccentric
    // ellipse alone gives centre errors of 1-3 px.
    int cornerIn = 0;
    for (int i = 300; i < 345; ++i)
      cornerIn += r.inlier[i];
    if (std::hypot(r.ellipse.cx - e.cx, r.ellipse.cy - e.cy) < 3.5 &&
        std::abs(r.ellipse.a - e.a) < 4 && cornerIn <= 4)
      ++good;
    else
      std::printf("trial %d: centre err %.2f, a err %.2f, corner inliers %d\n", trial,
                  std::hypot(r.ellipse.cx - e.cx, r.ellipse.cy - e.cy), r.ellipse.a - e.a,
                  cornerIn);
    EXPECT_GT(r.inlier_ratio, 0.6);
    EXPECT_LT(r.inlier_ratio, 0.9);
  }
  EXPECT_GE(good, 47);
}

TEST(EllipseFit, SampleFractionIsHonoured) {
  // With sample_fraction = 1 every hypothesis is the LS fit of all points: the outlier run
  // biases it, and the result still comes out through the inlier refit.
  std::mt19937 rng(9);
  const Ellipse e = E(0, 0, 50, 30, 0.1);
  auto pts = arc(e, 0, 1.2 * CV_PI, 200, 0.3, rng);
  RansacParams p;
  p.sample_fraction = 1.0;
  p.iterations = 3;
  RansacResult r;
  ASSERT_TRUE(ransacEllipse(pts, p, rng, r));
  EXPECT_EQ(r.hypotheses, 3);
  EXPECT_NEAR(r.ellipse.cx, 0, 1.0);
}

// Geometric refinement converges (stops by its own test, well before the cap) to the optimum
// of its robust cost: a refinement started at the truth with the same robust scale ends at the
// same ellipse. For edge-like noise (sigma 0.1 px) on a ring-edge ellipse the centre RMS is
// inside the half-arc goal of 0.3 px by a wide margin (measured 0.108 px) and far inside
// the 0.1 px goal for full arcs.
TEST(EllipseFit, GeometricRefinementAccuracy) {
  std::mt19937 rng(11);
  int its = 0, fits = 0;
  std::uniform_real_distribution<double> U(0, 2 * CV_PI);
  for (double span : {CV_PI, 2 * CV_PI}) {
    double se = 0;
    const int trials = 200;
    for (int t = 0; t < trials; ++t) {
      const Ellipse e = E(640, 360, 110, 60, U(rng));
      auto pts = arc(e, U(rng), span, static_cast<int>(span / (2 * CV_PI) * 500), 0.1, rng);
      RansacResult r;
      ASSERT_TRUE(ransacEllipse(pts, RansacParams(), rng, r));
      GeometricResult g, gt;
      ASSERT_TRUE(refineEllipseGeometric(pts, r.ellipse, GeometricParams(), g));
      EXPECT_TRUE(g.converged);
      EXPECT_LE(g.iterations, 15);
      GeometricParams same;
      same.fixed_sigma = g.sigma;
      ASSERT_TRUE(refineEllipseGeometric(pts, e, same, gt));
      EXPECT_TRUE(gt.converged);
      EXPECT_NEAR(g.ellipse.cx, gt.ellipse.cx, 1e-4);
      EXPECT_NEAR(g.ellipse.cy, gt.ellipse.cy, 1e-4);
      EXPECT_NEAR(g.ellipse.a, gt.ellipse.a, 1e-4);
      EXPECT_NEAR(g.ellipse.b, gt.ellipse.b, 1e-4);
      its += g.iterations;
      ++fits;
      se += std::pow(g.ellipse.cx - e.cx, 2) + std::pow(g.ellipse.cy - e.cy, 2);
      EXPECT_NEAR(g.rms, 0.1, 0.03);
      EXPECT_GT(g.inlier_ratio, 0.99);
      EXPECT_NEAR(g.arc_fraction, span / (2 * CV_PI), 0.02);
    }
    const double rms = std::sqrt(se / trials);
    EXPECT_LT(rms, span < 4 ? 0.13 : 0.02) << "span " << span;
  }
  std::printf("geometric refinement from the RANSAC start: %.1f iterations on average\n",
              double(its) / fits);
}

TEST(EllipseFit, GeometricRefinementIgnoresOutliers) {
  std::mt19937 rng(5);
  const Ellipse e = E(100, 100, 70, 50, 0.5);
  auto pts = arc(e, 0, 1.1 * CV_PI, 300, 0.1, rng);
  for (int i = 0; i < 30; ++i)
    pts[i * 10] += e.normal(0.0) * 3.0 + cv::Point2d(1, 0); // 10 % off by ~3 px
  Ellipse init = e;
  init.cx += 1.5;
  init.a -= 2;
  GeometricResult g;
  ASSERT_TRUE(refineEllipseGeometric(pts, init, GeometricParams(), g));
  EXPECT_LT(std::hypot(g.ellipse.cx - e.cx, g.ellipse.cy - e.cy), 0.1);
  EXPECT_GT(g.inlier_ratio, 0.88);
  EXPECT_LT(g.inlier_ratio, 0.95);
}
