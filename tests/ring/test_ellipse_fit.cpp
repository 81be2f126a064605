#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>

#include "ring/ellipse.h"
#include "ring/ellipse_fit.h"
#include "ring/sym5.h"

#include <Eigen/Eigenvalues>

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
  p.confidence = 0; // every one of `iterations` hypotheses
  RansacResult r;
  ASSERT_TRUE(ransacEllipse(pts, p, rng, r));
  EXPECT_EQ(r.hypotheses, 3);
  EXPECT_NEAR(r.ellipse.cx, 0, 1.0);
  // Adaptive stopping: every point is an inlier of the first hypothesis, one is enough.
  p.confidence = 0.999;
  ASSERT_TRUE(ransacEllipse(pts, p, rng, r));
  EXPECT_EQ(r.hypotheses, 1);
  EXPECT_NEAR(r.ellipse.cx, 0, 1.0);
}

// Adaptive stopping ends early on clean arcs, runs to the cap where outliers are many, finds the
// ellipse the full 64 hypotheses find (the inlier refit converges to the same one), and leaves
// the caller's generator in the same state (the next edge's samples do not depend on it).
TEST(EllipseFit, AdaptiveRansacFindsTheSameEllipse) {
  std::mt19937 gen(21);
  int same = 0, runs = 0, early = 0;
  double worst = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const Ellipse e = E(300, 200, 40 + trial, 25 + 0.5 * trial, 0.05 * trial);
    const bool outliers = trial % 2 == 1;
    auto pts = arc(e, 0.1 * trial, outliers ? CV_PI : 1.3 * CV_PI, 80 + 3 * trial, 0.5, gen);
    if (outliers) { // the corner run and scattered points of RansacRejectsOutliers
      const cv::Point2d end = pts.back(), t = -e.normal(0.1 * trial + CV_PI);
      for (int i = 0; i < 20; ++i)
        pts.push_back(end + t * (i * 0.9) + cv::Point2d(0.3 * i, 0));
      std::uniform_real_distribution<double> U(-40, 40);
      for (int i = 0; i < 6; ++i)
        pts[gen() % 80] += cv::Point2d(U(gen), U(gen));
    }
    const unsigned seed = gen();
    std::mt19937 r1(seed), r2(seed);
    RansacParams full, adaptive;
    full.confidence = 0;
    adaptive.confidence = 0.999;
    RansacResult a, b;
    ASSERT_TRUE(ransacEllipse(pts, full, r1, a));
    ASSERT_TRUE(ransacEllipse(pts, adaptive, r2, b));
    EXPECT_EQ(a.hypotheses, 64);
    EXPECT_LE(b.hypotheses, 64);
    EXPECT_EQ(r1(), r2()) << "generator state after the fit, trial " << trial;
    early += b.hypotheses < 64;
    ++runs;
    const double d =
        std::max({std::hypot(a.ellipse.cx - b.ellipse.cx, a.ellipse.cy - b.ellipse.cy),
                  std::abs(a.ellipse.a - b.ellipse.a), std::abs(a.ellipse.b - b.ellipse.b)});
    worst = std::max(worst, d);
    same += d < 1e-9;
    // Close enough to seed the same sub-pixel edge search (+-3 px window) in any case.
    EXPECT_LT(d, 0.5) << "trial " << trial;
    EXPECT_NEAR(a.inlier_ratio, b.inlier_ratio, 0.03) << "trial " << trial;
  }
  std::printf("adaptive RANSAC: %d of %d stopped early, %d of %d the same ellipse (1e-9 px), "
              "worst difference %.3g px\n",
              early, runs, same, runs, worst);
  EXPECT_GE(early, runs / 2);
  EXPECT_GE(same, runs * 3 / 4);
}

// The inverse-iteration solve of Taubin's pencil gives the generalized eigensolver's vector (to
// rounding) on the matrices of noisy arcs of every length, and a sample's fit goes through it.
TEST(EllipseFit, TaubinInverseIterationMatchesEigensolver) {
  std::mt19937 gen(5);
  std::uniform_real_distribution<double> U(0, 1);
  int compared = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Ellipse e =
        E(400 * U(gen), 300 * U(gen), 20 + 150 * U(gen), 10 + 10 * U(gen), 3 * U(gen));
    const int n = 6 + static_cast<int>(200 * U(gen) * U(gen));
    const auto pts = arc(e, 6 * U(gen), (0.3 + 1.7 * U(gen)) * CV_PI, n, 1.0 * U(gen), gen);
    // Taubin's matrices as fitEllipseTaubin builds them (normalised coordinates).
    double mx = 0, my = 0, r2 = 0;
    for (const auto &p : pts) {
      mx += p.x / n;
      my += p.y / n;
    }
    for (const auto &p : pts)
      r2 += ((p.x - mx) * (p.x - mx) + (p.y - my) * (p.y - my)) / n;
    const double s = std::sqrt(r2 / 2);
    Eigen::Matrix<double, 5, 1> mean = Eigen::Matrix<double, 5, 1>::Zero();
    Eigen::Matrix<double, 5, 5> M = Eigen::Matrix<double, 5, 5>::Zero();
    double sxx = 0, sxy = 0, syy = 0, sx = 0, sy = 0;
    for (const auto &p : pts) {
      const double x = (p.x - mx) / s, y = (p.y - my) / s;
      Eigen::Matrix<double, 5, 1> z;
      z << x * x, x * y, y * y, x, y;
      mean += z / n;
      M += z * z.transpose() / n;
      sxx += x * x / n;
      sxy += x * y / n;
      syy += y * y / n;
      sx += x / n;
      sy += y / n;
    }
    M -= mean * mean.transpose();
    Eigen::Matrix<double, 5, 5> N;
    N << 4 * sxx, 2 * sxy, 0, 2 * sx, 0, 2 * sxy, sxx + syy, 2 * sxy, sy, sx, 0, 2 * sxy, 4 * syy,
        0, 2 * sy, 2 * sx, sy, 0, 1, 0, 0, sx, 2 * sy, 0, 1;
    Eigen::Matrix<double, 5, 1> fast, plain, ref;
    ASSERT_TRUE(smallestGeneralizedEigenvector(M, N, fast));
    ASSERT_TRUE(smallestGeneralizedEigenvector(M, N, plain, true, false));
    ASSERT_TRUE(smallestGeneralizedEigenvector(M, N, ref, false));
    for (Eigen::Matrix<double, 5, 1> *t : {&fast, &plain}) {
      t->normalize();
      ref.normalize();
      if (t->dot(ref) < 0)
        *t = -*t;
      EXPECT_LT((*t - ref).lpNorm<Eigen::Infinity>(), 1e-9) << "trial " << trial << " n " << n;
    }
    ++compared;
  }
  EXPECT_EQ(compared, 400);
}

// The squared iteration (powers of M^-1 N by the hand-written Cholesky) gives the
// eigensolver's vector, and so the plain iteration's, on RANSAC-like samples: 6-40
// integer-rounded points of short and long arcs (where lambda1 / lambda2 is not small), with
// and without outliers; exact points (M singular to rounding) and collinear samples must not
// crash.
TEST(EllipseFit, SquaredInverseIterationMatchesPlainIteration) {
  std::mt19937 gen(17);
  std::uniform_real_distribution<double> U(0, 1);
  int compared = 0, exact = 0, wrongSq = 0, wrongPlain = 0;
  for (int trial = 0; trial < 600; ++trial) {
    const Ellipse e = E(400 * U(gen), 300 * U(gen), 15 + 150 * U(gen), 5 + 40 * U(gen), 3 * U(gen));
    const int n = 6 + static_cast<int>(34 * U(gen));
    auto pts = arc(e, 6 * U(gen), (0.2 + 1.8 * U(gen)) * CV_PI, n, 0, gen);
    const int kind = trial % 4;
    if (kind == 1 || kind == 2) // contour pixels (kind 2: and a few outliers)
      for (auto &p : pts)
        p = cv::Point2d(std::round(p.x), std::round(p.y));
    if (kind == 2)
      for (int j = 0; j < n; j += 5)
        pts[j].x += 4 * U(gen) - 2;
    if (kind == 3 && trial % 8 == 3) // collinear
      for (int j = 0; j < n; ++j)
        pts[j] = cv::Point2d(10 + j, 20 + 2 * j);
    Ellipse a;
    // fitEllipseTaubin goes through the squared iteration; the test builds the same matrices
    // (the same code as the fit, repeated here).
    const bool okA = fitEllipseTaubin(pts, a);
    double mx = 0, my = 0, r2 = 0;
    for (const auto &p : pts) {
      mx += p.x / n;
      my += p.y / n;
    }
    for (const auto &p : pts)
      r2 += ((p.x - mx) * (p.x - mx) + (p.y - my) * (p.y - my)) / n;
    const double s = std::sqrt(r2 / 2);
    Eigen::Matrix<double, 5, 1> mean = Eigen::Matrix<double, 5, 1>::Zero();
    Eigen::Matrix<double, 5, 5> M = Eigen::Matrix<double, 5, 5>::Zero();
    double sxx = 0, sxy = 0, syy = 0, sx = 0, sy = 0;
    for (const auto &p : pts) {
      const double x = (p.x - mx) / s, y = (p.y - my) / s;
      Eigen::Matrix<double, 5, 1> z;
      z << x * x, x * y, y * y, x, y;
      mean += z / n;
      M += z * z.transpose() / n;
      sxx += x * x / n;
      sxy += x * y / n;
      syy += y * y / n;
      sx += x / n;
      sy += y / n;
    }
    M -= mean * mean.transpose();
    Eigen::Matrix<double, 5, 5> N;
    N << 4 * sxx, 2 * sxy, 0, 2 * sx, 0, 2 * sxy, sxx + syy, 2 * sxy, sy, sx, 0, 2 * sxy, 4 * syy,
        0, 2 * sy, 2 * sx, sy, 0, 1, 0, 0, sx, 2 * sy, 0, 1;
    // The reference: Eigen's generalized eigensolver, where the smallest eigenvalue is
    // separated (collinear samples have three zero eigenvalues: any vector of that space).
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix<double, 5, 5>> ges(M, N);
    ASSERT_EQ(ges.info(), Eigen::Success);
    const auto ev = ges.eigenvalues();
    const double gap = ev(1) - ev(0);
    if (!(gap > 1e-6 * ev(4)))
      continue;
    Eigen::Matrix<double, 5, 1> ref = ges.eigenvectors().col(0).normalized(), sq, plain;
    const double tol = 1e-10 + 1e-12 * ev(4) / gap;
    auto diff = [&](Eigen::Matrix<double, 5, 1> t) {
      t.normalize();
      return std::min((t - ref).lpNorm<Eigen::Infinity>(), (t + ref).lpNorm<Eigen::Infinity>());
    };
    const bool okS = smallestGeneralizedEigenvector(M, N, sq, true, true);
    const bool okP = smallestGeneralizedEigenvector(M, N, plain, true, false);
    if (kind == 1 || kind == 2) {
      ASSERT_TRUE(okS && okP) << "trial " << trial;
      EXPECT_LT(diff(sq), tol) << "trial " << trial << " n " << n << " kind " << kind;
      EXPECT_LT(diff(plain), tol) << "trial " << trial << " n " << n;
      ++compared;
    } else {
      // Exact points: M is singular to rounding, and both iterations may settle on a wrong
      // vector (their factorisations of M lose the null direction): counted, not asserted
      // (RANSAC's samples of integer contour points have a regular M).
      wrongSq += okS && !(diff(sq) < 1e-6);
      wrongPlain += okP && !(diff(plain) < 1e-6);
      ++exact;
    }
    if (okA && kind == 0) {
      const Ellipse en = e.normalised();
      EXPECT_NEAR(a.cx, en.cx, 1e-6 * en.a) << "trial " << trial;
      EXPECT_NEAR(a.a, en.a, 1e-6 * en.a) << "trial " << trial;
    }
  }
  std::printf("Taubin solves: %d noisy samples compared; exact points: %d, wrong vectors: squared "
              "%d, plain %d\n",
              compared, exact, wrongSq, wrongPlain);
  EXPECT_GT(compared, 250);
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

namespace {

// Trials of two geometric-fit configurations that must take the same steps: full and half arcs
// with noise and outliers, from RANSAC starts and (every third trial) a far start moved by up to
// far_shift px in x, scaled by far_scale in a and turned by far_turn rad (IRLS steps, indefinite
// Newton systems); every fourth trial with the placement pass's stop. Each fit pair must agree in
// iterations and convergence and in the ellipse to 1e-6 px; returns the fits compared (itsA, itsB:
// the iterations each configuration took).
struct FitPairTrials {
  std::uint32_t seed;
  int min_points;
  double far_shift, far_scale, far_turn;
};

int compareGeometricFits(const FitPairTrials &T, GeometricParams a, GeometricParams b, int &itsA,
                         int &itsB, double &worst) {
  std::mt19937 rng(T.seed);
  std::uniform_real_distribution<double> U(0, 1);
  int compared = 0;
  itsA = itsB = 0;
  worst = 0;
  for (int t = 0; t < 240; ++t) {
    const Ellipse e = E(640, 360, 30 + 120 * U(rng), 12 + 40 * U(rng), 3 * U(rng));
    const double span = (0.4 + 1.6 * U(rng)) * CV_PI;
    const int n = T.min_points + static_cast<int>(300 * U(rng));
    auto pts = arc(e, 6 * U(rng), span, n, 0.05 + 0.3 * U(rng), rng);
    for (int j = 0; j < n; j += 9 + t % 7)
      pts[j] += e.normal(0.3 * j) * (1 + 3 * U(rng)); // outliers
    Ellipse init = e;
    if (t % 3 == 0) { // far start
      init.cx += 2 * T.far_shift * U(rng) - T.far_shift;
      init.a *= T.far_scale;
      init.theta += T.far_turn;
    } else {
      RansacResult r;
      if (!ransacEllipse(pts, RansacParams(), rng, r))
        continue;
      init = r.ellipse;
    }
    GeometricParams pa = a, pb = b;
    if (t % 4 == 1)
      pa.stop_step_px = pb.stop_step_px = 0.01;
    GeometricResult ga, gb;
    const bool okA = refineEllipseGeometric(pts, init, pa, ga);
    const bool okB = refineEllipseGeometric(pts, init, pb, gb);
    EXPECT_EQ(okA, okB) << "trial " << t;
    if (!okA || !okB)
      continue;
    EXPECT_EQ(ga.iterations, gb.iterations) << "trial " << t;
    EXPECT_EQ(ga.converged, gb.converged) << "trial " << t;
    EXPECT_NEAR(ga.sigma, gb.sigma, 1e-12) << "trial " << t;
    EXPECT_NEAR(ga.ellipse.cx, gb.ellipse.cx, 1e-6) << "trial " << t;
    EXPECT_NEAR(ga.ellipse.cy, gb.ellipse.cy, 1e-6) << "trial " << t;
    EXPECT_NEAR(ga.ellipse.a, gb.ellipse.a, 1e-6) << "trial " << t;
    EXPECT_NEAR(ga.ellipse.b, gb.ellipse.b, 1e-6) << "trial " << t;
    EXPECT_NEAR(angDiff(ga.ellipse.theta, gb.ellipse.theta) * ga.ellipse.a, 0, 1e-6);
    worst = std::max(
        {worst, std::abs(ga.ellipse.cx - gb.ellipse.cx), std::abs(ga.ellipse.cy - gb.ellipse.cy),
         std::abs(ga.ellipse.a - gb.ellipse.a), std::abs(ga.ellipse.b - gb.ellipse.b)});
    EXPECT_NEAR(ga.rms, gb.rms, 1e-7);
    EXPECT_EQ(ga.inlier_ratio, gb.inlier_ratio);
    itsA += ga.iterations;
    itsB += gb.iterations;
    ++compared;
  }
  return compared;
}

} // namespace

// The default geometric fit (the Schur complement and the trial cost folded into the
// iteration's passes) takes the reference's steps: the same iteration count and the same
// ellipse to rounding (amplified along the flat valley of half arcs: < 1e-6 px), from RANSAC starts
// on full and half arcs with noise and outliers, from a far start (IRLS steps and indefinite Newton
// systems), and with the placement pass's stop.
TEST(EllipseFit, FoldedEliminationMatchesReference) {
  GeometricParams fold, ref;
  ref.reference = true;
  int itsFold = 0, itsRef = 0;
  double worst = 0;
  const int compared =
      compareGeometricFits({23, 60, 1.5, 0.95, 0.05}, fold, ref, itsFold, itsRef, worst);
  std::printf(
      "folded elimination: %d fits compared, %d / %d iterations, worst difference %.2g px\n",
      compared, itsFold, itsRef, worst);
  EXPECT_GT(compared, 200);
}

// The 4-wide AVX2 main and trial passes (GeometricParams::simd) take the portable loops' steps:
// the same iteration count and the same ellipse to rounding (< 1e-6 px, as the folded
// elimination against the reference), on full and half arcs with noise and outliers, point
// counts that are not multiples of 4 (the scalar tail), far starts (IRLS steps, indefinite
// Newton systems and phase steps >= 0.05 rad, rotated lane by lane) and the placement stop.
TEST(EllipseFit, SimdPassesMatchPortable) {
  GeometricParams vec, portable;
  portable.simd = false;
  int its = 0, itsPortable = 0;
  double worst = 0;
  const int compared =
      compareGeometricFits({31, 7, 3.0, 0.9, 0.1}, vec, portable, its, itsPortable, worst);
  std::printf("AVX2 passes: %d fits compared, %d iterations, worst difference %.2g px\n", compared,
              its, worst);
  EXPECT_GT(compared, 200);
}

// The placement pass's stop (steps < 0.01 px) ends near the full fit (half and full arcs with
// edge-like noise: worst 0.037 px, on a half arc's flat valley; the next pass's points move the
// ellipse by 0.1-0.3 px) and never takes more iterations.
TEST(EllipseFit, PlacementStopEndsNearTheOptimum) {
  std::mt19937 rng(29);
  std::uniform_real_distribution<double> U(0, 1);
  int its = 0, itsFull = 0, fits = 0;
  double worst = 0;
  for (int t = 0; t < 200; ++t) {
    const Ellipse e = E(640, 360, 30 + 120 * U(rng), 12 + 40 * U(rng), 3 * U(rng));
    const double span = (0.8 + 1.2 * U(rng)) * CV_PI;
    auto pts = arc(e, 6 * U(rng), span, 100 + static_cast<int>(200 * U(rng)), 0.1, rng);
    RansacResult r;
    if (!ransacEllipse(pts, RansacParams(), rng, r))
      continue;
    GeometricParams place;
    place.stop_step_px = 0.01;
    GeometricResult gp, gfull;
    ASSERT_TRUE(refineEllipseGeometric(pts, r.ellipse, place, gp));
    ASSERT_TRUE(refineEllipseGeometric(pts, r.ellipse, GeometricParams(), gfull));
    EXPECT_LE(gp.iterations, gfull.iterations);
    const double d = std::max(
        {std::hypot(gp.ellipse.cx - gfull.ellipse.cx, gp.ellipse.cy - gfull.ellipse.cy),
         std::abs(gp.ellipse.a - gfull.ellipse.a), std::abs(gp.ellipse.b - gfull.ellipse.b)});
    worst = std::max(worst, d);
    EXPECT_LT(d, 0.05) << "trial " << t;
    its += gp.iterations;
    itsFull += gfull.iterations;
    ++fits;
  }
  std::printf("placement stop: %d fits, %.2f vs %.2f iterations, worst difference %.2g px\n", fits,
              double(its) / fits, double(itsFull) / fits, worst);
  EXPECT_GT(fits, 180);
  EXPECT_LT(its, itsFull);
}

// The quadratic stop (a Newton step below sqrt(stop / 1000 px^-1) ends the fit) ends at the
// stop tolerance's level from a fit run to a 1e-12 px step (measured worst 1.1e-5 px for the
// 1e-5 px stop), on half and full arcs with edge-like noise and outliers.
TEST(EllipseFit, QuadraticStopEndsWithinTheTolerance) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> U(0, 1);
  double worst = 0;
  int fits = 0, its = 0, itsTight = 0;
  for (int t = 0; t < 200; ++t) {
    const Ellipse e = E(640, 360, 30 + 120 * U(rng), 12 + 40 * U(rng), 3 * U(rng));
    auto pts = arc(e, 6 * U(rng), (0.8 + 1.2 * U(rng)) * CV_PI,
                   100 + static_cast<int>(200 * U(rng)), 0.1, rng);
    for (size_t j = 0; j < pts.size(); j += 13)
      pts[j] += e.normal(0.1 * j) * 2.0;
    RansacResult r;
    if (!ransacEllipse(pts, RansacParams(), rng, r))
      continue;
    GeometricParams tight;
    tight.stop_step_px = 1e-12;
    GeometricResult g, gt;
    ASSERT_TRUE(refineEllipseGeometric(pts, r.ellipse, GeometricParams(), g));
    ASSERT_TRUE(refineEllipseGeometric(pts, r.ellipse, tight, gt));
    const double d =
        std::max({std::hypot(g.ellipse.cx - gt.ellipse.cx, g.ellipse.cy - gt.ellipse.cy),
                  std::abs(g.ellipse.a - gt.ellipse.a), std::abs(g.ellipse.b - gt.ellipse.b)});
    worst = std::max(worst, d);
    EXPECT_LT(d, 3e-5) << "trial " << t;
    its += g.iterations;
    itsTight += gt.iterations;
    ++fits;
  }
  std::printf("quadratic stop: %d fits, %.2f iterations (%.2f to 1e-12 px), worst %.2g px\n", fits,
              double(its) / fits, double(itsTight) / fits, worst);
  EXPECT_GT(fits, 180);
}

namespace {

// Eberly's foot point with Newton from the left end of the bracket (the former start), phase by
// atan2 of the foot: the reference for the warm-started EllipseDistance.
double refOrthogonalDistance(const Ellipse &e, const cv::Point2d &p, double &phase) {
  const double c = std::cos(e.theta), s = std::sin(e.theta);
  const double dx = p.x - e.cx, dy = p.y - e.cy;
  double u = c * dx + s * dy, v = -s * dx + c * dy, a = e.a, b = e.b;
  const bool swapped = b > a;
  if (swapped) {
    std::swap(a, b);
    std::swap(u, v);
  }
  const double y0 = std::abs(u), y1 = std::abs(v);
  double x0, x1;
  if (y1 > 0 && y0 > 0) {
    const double z0 = y0 / a, z1 = y1 / b, g = z0 * z0 + z1 * z1 - 1;
    const double r0 = (a / b) * (a / b), n0 = r0 * z0;
    double s0 = z1 - 1, s1 = g < 0 ? 0 : std::hypot(n0, z1) - 1, sm = 0.5 * (s0 + s1);
    for (int it = 0; it < 2000 && g != 0; ++it) { // plain bisection, to the last bit
      const double q0 = n0 / (sm + r0), q1 = z1 / (sm + 1), gg = q0 * q0 + q1 * q1 - 1;
      (gg > 0 ? s0 : s1) = sm;
      const double next = 0.5 * (s0 + s1);
      if (next == sm || gg == 0)
        break;
      sm = next;
    }
    x0 = g != 0 ? r0 * y0 / (sm + r0) : y0;
    x1 = g != 0 ? y1 / (sm + 1) : y1;
  } else if (y1 > 0) {
    x0 = 0;
    x1 = b;
  } else if (a * y0 < a * a - b * b) {
    const double xd = a * y0 / (a * a - b * b);
    x0 = a * xd;
    x1 = b * std::sqrt(std::max(0.0, 1 - xd * xd));
  } else {
    x0 = a;
    x1 = 0;
  }
  double fu = u < 0 ? -x0 : x0, fv = v < 0 ? -x1 : x1;
  if (swapped)
    std::swap(fu, fv);
  phase = std::atan2(fv / e.b, fu / e.a);
  const double d = std::hypot(x0 - y0, x1 - y1);
  return (y0 * y0) / (a * a) + (y1 * y1) / (b * b) > 1.0 ? d : -d;
}

} // namespace

// The distance started at s = 0 (and its phase as a unit vector) gives the bisected foot point
// to rounding: near points (what the fits evaluate), far points inside and outside, points on
// the axes and at the centre, thin and round ellipses, a > b and b > a.
TEST(Ellipse, WarmStartedDistanceMatchesBisection) {
  std::mt19937 gen(17);
  std::uniform_real_distribution<double> U(0, 1);
  int n = 0;
  for (int k = 0; k < 200; ++k) {
    const double a = 5 + 300 * U(gen), b = a * (k % 3 == 0 ? 0.03 + 0.1 * U(gen) : 0.2 + U(gen));
    const Ellipse e = E(500 * U(gen), 400 * U(gen), a, b, 6 * U(gen) - 3);
    const EllipseDistance dist(e);
    for (int j = 0; j < 50; ++j) {
      const double phi = 2 * CV_PI * U(gen);
      const double off =
          j < 25 ? 2 * U(gen) - 1 : (j < 40 ? (U(gen) - 0.9) * e.b : 3 * e.a * U(gen));
      cv::Point2d p = e.point(phi) + off * e.normal(phi);
      if (j == 48)
        p = {e.cx, e.cy};
      if (j == 49) // on the major axis, inside
        p = cv::Point2d(e.cx, e.cy) + 0.5 * e.a * cv::Point2d(std::cos(e.theta), std::sin(e.theta));
      double refPhase = 0, cp = 0, sp = 0, phase = 0;
      double ref = refOrthogonalDistance(e, p, refPhase);
      if (j >= 48) { // on the axis (rounding off it): brute force, the root search is degenerate
        double best = 1e9;
        for (int i = 0; i < 30000; ++i)
          best = std::min(best, cv::norm(p - e.point(2 * CV_PI * i / 30000)));
        EXPECT_NEAR(dist(p), -best, 1e-3 * (1 + e.a / 100)) << k << " " << j;
        continue;
      }
      const double d = dist(p, &cp, &sp);
      EXPECT_NEAR(d, ref, 1e-9 * (1 + e.a)) << k << " " << j;
      EXPECT_NEAR(orthogonalDistance(e, p, &phase), ref, 1e-9 * (1 + e.a));
      EXPECT_NEAR(std::remainder(phase - refPhase, 2 * CV_PI), 0, 1e-7) << k << " " << j;
      EXPECT_NEAR(cp, std::cos(refPhase), 1e-7);
      EXPECT_NEAR(sp, std::sin(refPhase), 1e-7);
      ++n;
    }
  }
  EXPECT_EQ(n, 200 * 48);
}

// The geometric fit's update for the Jacobian rows ax = (1, 0, ...) and ay = (0, 1, ...) gives
// exactly the two full rank-1 updates it replaces.
// EllipseDistance::many (4 points at a time in AVX2) equals operator() bit for bit: distances
// and foot phases of points inside, outside, near and on the ellipse, on its axes (the special
// cases, done by operator()), for thin, round and b > a ellipses, odd counts (the tail).
TEST(Ellipse, BatchDistanceIsBitIdenticalToSingle) {
  std::mt19937 rng(37);
  std::uniform_real_distribution<double> U(0, 1);
  int special = 0;
  for (int t = 0; t < 300; ++t) {
    const double a = 3 + 200 * U(rng), b = a * (t % 3 == 0 ? 0.03 + 0.2 * U(rng) : U(rng) * 1.5);
    const Ellipse e = E(640 * U(rng), 360 * U(rng), a, std::max(b, 0.5), 6 * U(rng) - 3);
    const int n = 1 + static_cast<int>(80 * U(rng));
    std::vector<cv::Point2d> pts(n);
    for (int i = 0; i < n; ++i) {
      const double phi = 2 * CV_PI * U(rng), r = (i % 5 == 0) ? 1.0 : 2 * U(rng);
      cv::Point2d q = e.point(phi);
      pts[i] = cv::Point2d(e.cx, e.cy) + r * (q - cv::Point2d(e.cx, e.cy));
      if (i % 11 == 3) { // on an axis of the ellipse frame
        pts[i] = cv::Point2d(e.cx, e.cy) +
                 1.7 * U(rng) * a * cv::Point2d(std::cos(e.theta), std::sin(e.theta));
        ++special;
      }
      if (i % 13 == 7)
        pts[i] = cv::Point2d(e.cx, e.cy); // the centre
    }
    const EllipseDistance dist(e);
    std::vector<double> d(n), c(n), sn(n), d2(n);
    dist.many(pts.data(), n, d.data(), c.data(), sn.data());
    dist.many(pts.data(), n, d2.data(), nullptr, nullptr);
    for (int i = 0; i < n; ++i) {
      double cc, ss;
      const double r = dist(pts[i], &cc, &ss);
      EXPECT_EQ(d[i], r) << "trial " << t << " point " << i;
      EXPECT_EQ(d2[i], r) << "trial " << t << " point " << i;
      EXPECT_EQ(c[i], cc) << "trial " << t << " point " << i;
      EXPECT_EQ(sn[i], ss) << "trial " << t << " point " << i;
    }
  }
  EXPECT_GT(special, 100);
}

TEST(EllipseFit, UnitPairUpdateMatchesTwoOuterProducts) {
  std::mt19937 gen(3);
  std::normal_distribution<double> N(0, 10);
  Sym5 full, pair;
  for (int i = 0; i < 1000; ++i) {
    const double ax[5] = {1, 0, N(gen), N(gen), N(gen)}, ay[5] = {0, 1, N(gen), N(gen), N(gen)};
    const double w = std::abs(N(gen));
    full.addOuter(ax, w);
    full.addOuter(ay, w);
    pair.addUnitPair(ax, ay, w);
  }
  for (int k = 0; k < 15; ++k)
    EXPECT_EQ(full.v[k], pair.v[k]) << k;
}

// The thin edge of an edge-on band (b/a 0.04, b = 6 px) as contour points of the half-resolution
// mask (a 2 px grid): most 10 % samples of these points give a hyperbola or a needle below the
// axis-ratio limit, and 28 of 60 draws have no acceptable hypothesis among 64 (two of the
// benchmark's edge-on bands were lost so, each by one of five seeds). The rounds with 30 % and
// 60 % samples (retry_sample_fraction), drawn only after a round without any ellipse, average
// the quantisation out: every draw then gives an ellipse, within 3 px of the arc's middle (the
// sub-pixel search's reach).
TEST(EllipseFit, RansacRetriesThinQuantisedEdgesWithLargerSamples) {
  const Ellipse e = E(655.3, 554.1, 154, 6.06, -0.79);
  std::vector<cv::Point2d> pts;
  cv::Point2d last(-1e9, -1e9);
  for (double phi = -0.15; phi < CV_PI + 0.15; phi += 0.002) {
    const cv::Point2d p = e.point(phi);
    const cv::Point2d q(2 * std::floor(p.x / 2) + 0.5, 2 * std::floor(p.y / 2) + 0.5);
    if (q != last)
      pts.push_back(q);
    last = q;
  }
  RansacParams once, twice;
  once.retry_sample_fraction = 0;
  once.limits.min_semi_axis = twice.limits.min_semi_axis = 4;
  int failedOnce = 0, failedTwice = 0, retried = 0;
  double worst = 0;
  for (std::uint32_t seed = 1; seed <= 60; ++seed) {
    std::mt19937 r1(seed), r2(seed);
    RansacResult a, b;
    failedOnce += !ransacEllipse(pts, once, r1, a);
    const bool ok = ransacEllipse(pts, twice, r2, b);
    failedTwice += !ok;
    retried += b.hypotheses > twice.iterations;
    if (ok)
      worst = std::max(worst, std::abs(orthogonalDistance(b.ellipse, e.point(CV_PI / 2))));
  }
  std::printf("thin edge, %zu points: failed %d/60 with one round, %d/60 with the retry (%d "
              "retried), worst distance at the arc's middle %.2f px\n",
              pts.size(), failedOnce, failedTwice, retried, worst);
  EXPECT_GT(failedOnce, 0);
  EXPECT_EQ(failedTwice, 0);
  EXPECT_EQ(retried, failedOnce);
  EXPECT_LT(worst, 3.0);
}
