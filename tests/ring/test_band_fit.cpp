// The joint band fit against exact ground truth: edge points generated on the front-facing
// halves of the two edge circles of a (straight or bent) band on a cylinder, as the arm shows
// them. Tolerances: exact data must be fitted exactly; noisy data within the goals
// (3-D centre <= 0.3 mm RMS, normal <= 2 deg RMS, half-arc edge-ellipse centre <= 0.3 px RMS).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "ring/band_fit.h"
#include "ring/circle_pose.h"

using namespace sf::ring;

namespace {

const double kR = 7.0, kW = 3.0;

// Points on the front-facing half of each edge circle (cylinder surface facing the camera).
void bandPoints(const sf::CameraModel &cam, const BandModel &m, std::vector<cv::Point2d> pts[2],
                double sigma, std::mt19937 &rng, double outlier_frac = 0) {
  std::normal_distribution<double> N(0, 1);
  std::uniform_real_distribution<double> U(0, 1);
  for (int k = 0; k < 2; ++k) {
    pts[k].clear();
    cv::Vec3d c, n;
    bandEdgeCircle(m, kW, k == 0 ? -1 : 1, c, n);
    cv::Vec3d u = cv::normalize(n.cross(cv::Vec3d(0.3, 1, 0.2)));
    const cv::Vec3d v = n.cross(u);
    for (int i = 0; i < 720; ++i) {
      const double a = 2 * CV_PI * i / 720;
      const cv::Vec3d radial = std::cos(a) * u + std::sin(a) * v;
      const cv::Vec3d X = c + kR * radial;
      if (radial.dot(X) >= 0)
        continue; // back half: hidden by the arm
      cv::Point2d p = projectUndistorted(cam, X);
      // Noise along the image normal of the curve (the edge locator's error direction).
      const cv::Point2d p2 =
          projectUndistorted(cam, c + kR * (std::cos(a + 1e-4) * u + std::sin(a + 1e-4) * v));
      cv::Point2d t = p2 - p;
      t *= 1.0 / std::hypot(t.x, t.y);
      double d = sigma * N(rng);
      if (U(rng) < outlier_frac)
        d += (U(rng) < 0.5 ? -1 : 1) * (2 + 3 * U(rng));
      p += d * cv::Point2d(-t.y, t.x);
      pts[k].push_back(p);
    }
  }
}

BandModel randomBand(std::mt19937 &rng, double zmin, double zmax, double bend) {
  std::uniform_real_distribution<double> U(-1, 1), Z(zmin, zmax);
  BandModel m;
  m.center = cv::Vec3d(15 * U(rng), 9 * U(rng), Z(rng));
  // View angles between 20 and 85 deg (grazing views included: b/a down to ~0.1).
  for (;;) {
    m.normal = cv::normalize(cv::Vec3d(U(rng), U(rng), 0.6 * U(rng)));
    const double view = axisAngleDeg(m.normal, cv::normalize(m.center));
    if (view > 20 && view < 85)
      break;
  }
  cv::Vec3d d = cv::normalize(cv::Vec3d(U(rng), U(rng), U(rng)).cross(m.normal));
  m.half_bend = bend * d;
  return m;
}

BandModel perturbed(const BandModel &m, std::mt19937 &rng, double dc, double dn_rad) {
  std::normal_distribution<double> N(0, 1);
  BandModel o = m;
  o.center += dc * cv::Vec3d(N(rng), N(rng), N(rng));
  o.normal = cv::normalize(m.normal + dn_rad * cv::Vec3d(N(rng), N(rng), N(rng)));
  o.half_bend = cv::Vec3d(0, 0, 0);
  return o;
}

double centreErr(const Ellipse &a, const Ellipse &b) {
  return std::hypot(a.cx - b.cx, a.cy - b.cy);
}

} // namespace

TEST(BandFit, EdgeCircleOfABentBandLiesOnTheArc) {
  BandModel m;
  m.center = cv::Vec3d(1, 2, 50);
  m.normal = cv::Vec3d(0, 0, 1);
  m.half_bend = cv::Vec3d(0.1, 0, 0); // kappa = 2 * 0.1 / 3 per mm, bending towards +x
  cv::Vec3d c, n;
  bandEdgeCircle(m, kW, 1, c, n);
  const double kappa = 2 * 0.1 / kW, t = 0.5 * kW;
  EXPECT_NEAR(c[0], 1 + (1 - std::cos(kappa * t)) / kappa, 1e-12);
  EXPECT_NEAR(c[2], 50 + std::sin(kappa * t) / kappa, 1e-12);
  EXPECT_NEAR(n[0], std::sin(0.1), 1e-12);
  bandEdgeCircle(m, kW, -1, c, n);
  EXPECT_NEAR(c[0], 1 + (1 - std::cos(kappa * t)) / kappa, 1e-12); // same side of the chord
  EXPECT_NEAR(c[2], 50 - std::sin(kappa * t) / kappa, 1e-12);
  EXPECT_NEAR(n[0], -std::sin(0.1), 1e-12);
}

// Exact half arcs, straight and bent bands, 40-80 mm, from a start 0.5 mm / 2 deg off.
TEST(BandFit, ExactHalfArcsAreFittedExactly) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(11);
  BandFitter fitter;
  BandFitParams p;
  // With the bend asymmetry (9 parameters) one of these exact fits needs more than the
  // detector's 20 iterations to reach 1e-3 px (its flat direction); 30 on the benchmark lost a
  // ring (114 -> 113 of 116), so the detector keeps 20.
  p.iterations = 30;
  int n = 0;
  for (int t = 0; t < 60; ++t) {
    const BandModel truth = randomBand(rng, 40, 80, t % 2 ? 0.03 : 0.0);
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, pts, 0, rng);
    if (pts[0].size() < 50 || pts[1].size() < 50)
      continue;
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const int side[2] = {-1, 1};
    BandFitResult r;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, perturbed(truth, rng, 0.3, 0.035), p, r))
        << "trial " << t;
    ++n;
    EXPECT_LT(cv::norm(r.model.center - truth.center), 2e-3) << "trial " << t;
    EXPECT_LT(axisAngleDeg(r.model.normal, truth.normal), 0.02) << "trial " << t;
    EXPECT_LT(r.rms_px, 1e-3) << "trial " << t << " iterations " << r.iterations;
    for (int k = 0; k < 2; ++k) {
      cv::Vec3d c, nk;
      bandEdgeCircle(truth, kW, k == 0 ? -1 : 1, c, nk);
      Ellipse e;
      ASSERT_TRUE(projectCircle(cam, c, nk, kR, e));
      EXPECT_LT(centreErr(r.edges[k], e), 0.01) << "trial " << t;
    }
  }
  EXPECT_GT(n, 40);
}

// Edge-point noise of 0.1 px (what the sub-pixel locator gives at 2 DN) and 5 % outliers on
// half arcs at 70-80 mm, the hardest range: within the goals.
TEST(BandFit, NoisyHalfArcsAt70To80mmMeetTheGoals) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(5);
  BandFitter fitter;
  BandFitParams p;
  double sc = 0, sn = 0, se = 0;
  int n = 0, ne = 0;
  for (int t = 0; t < 80; ++t) {
    const BandModel truth = randomBand(rng, 70, 80, 0.025 * (t % 3));
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, pts, 0.1, rng, 0.05);
    if (pts[0].size() < 50 || pts[1].size() < 50)
      continue;
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const int side[2] = {-1, 1};
    BandFitResult r;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, perturbed(truth, rng, 0.3, 0.035), p, r));
    ++n;
    sc += std::pow(cv::norm(r.model.center - truth.center), 2);
    sn += std::pow(axisAngleDeg(r.model.normal, truth.normal), 2);
    for (int k = 0; k < 2; ++k) {
      cv::Vec3d c, nk;
      bandEdgeCircle(truth, kW, k == 0 ? -1 : 1, c, nk);
      Ellipse e;
      ASSERT_TRUE(projectCircle(cam, c, nk, kR, e));
      se += std::pow(centreErr(r.edges[k], e), 2);
      ++ne;
    }
    EXPECT_GT(r.inlier_ratio, 0.85);
  }
  ASSERT_GT(n, 50);
  EXPECT_LT(std::sqrt(sc / n), 0.3);
  EXPECT_LT(std::sqrt(sn / n), 2.0);
  EXPECT_LT(std::sqrt(se / ne), 0.3);
}

// One edge only: the fit still runs (5 parameters, no bend); bad input is refused.
TEST(BandFit, OneEdgeAndBadInput) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(3);
  BandModel truth = randomBand(rng, 50, 60, 0);
  std::vector<cv::Point2d> pts[2];
  bandPoints(cam, truth, pts, 0, rng);
  BandFitter fitter;
  BandFitParams p;
  BandFitResult r;
  const int side[2] = {-1, 1};
  const std::vector<cv::Point2d> *one[2] = {&pts[0], nullptr};
  ASSERT_TRUE(fitter.fit(one, side, cam, kR, kW, perturbed(truth, rng, 0.1, 0.01), p, r));
  EXPECT_LT(r.rms_px, 1e-3);
  EXPECT_LT(cv::norm(r.model.half_bend), 1e-12);
  const std::vector<cv::Point2d> *none[2] = {nullptr, nullptr};
  EXPECT_FALSE(fitter.fit(none, side, cam, kR, kW, truth, p, r));
  const std::vector<cv::Point2d> *both[2] = {&pts[0], &pts[1]};
  const int same[2] = {1, 1};
  EXPECT_FALSE(fitter.fit(both, same, cam, kR, kW, truth, p, r));
  sf::CameraModel bad;
  EXPECT_FALSE(fitter.fit(both, side, bad, kR, kW, truth, p, r));
  std::vector<cv::Point2d> few(pts[0].begin(), pts[0].begin() + 3);
  const std::vector<cv::Point2d> *fewp[2] = {&few, nullptr};
  EXPECT_FALSE(fitter.fit(fewp, side, cam, kR, kW, truth, p, r));
  std::vector<cv::Point2d> nanp(20, cv::Point2d(NAN, NAN));
  const std::vector<cv::Point2d> *nanpp[2] = {&nanp, &pts[1]};
  EXPECT_FALSE(fitter.fit(nanpp, side, cam, kR, kW, truth, p, r));
}

// The fit converges to the optimum of its cost: with 0.1 px noise and 5 % outliers it stops
// before the iteration cap, and two starts 0.3 mm / 2 deg off end at the same model whenever
// they end in the same basin (inlier RMS within 10 %; at grazing views a start can end in a
// false minimum with several times the residual, which the detector's start guard and branch
// choice deal with). The old IRLS with a fresh MAD scale every iteration stopped at the cap on
// 1 in 4 real bands still moving 4-6 um per iteration, so its result depended on the start.
TEST(BandFit, ConvergesToTheSameOptimumFromDifferentStarts) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(9);
  BandFitter fitter;
  BandFitParams p;
  int n = 0, same = 0, its = 0;
  for (int t = 0; t < 40; ++t) {
    const BandModel truth = randomBand(rng, 40, 80, 0.025 * (t % 3));
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, pts, 0.1, rng, 0.05);
    if (pts[0].size() < 50 || pts[1].size() < 50)
      continue;
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const int side[2] = {-1, 1};
    BandFitResult a, b;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, perturbed(truth, rng, 0.3, 0.035), p, a));
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, perturbed(truth, rng, 0.3, 0.035), p, b));
    ++n;
    its += a.iterations + b.iterations;
    EXPECT_LT(a.iterations, p.iterations) << "trial " << t;
    EXPECT_LT(b.iterations, p.iterations) << "trial " << t;
    if (std::abs(a.rms_px - b.rms_px) > 0.1 * std::min(a.rms_px, b.rms_px))
      continue; // different basins
    ++same;
    EXPECT_LT(cv::norm(a.model.center - b.model.center), 1e-3) << "trial " << t; // 1 um
    // The bend asymmetry's direction is flat (its prior is what holds it): the fit stops on
    // the valley floor within a few 1e-3 deg of the normal (measured: up to 2.3e-3 with the
    // 0.0025 rad prior, 6.1e-3 with the 0.005 rad default since the seventh session).
    EXPECT_LT(axisAngleDeg(a.model.normal, b.model.normal), 8e-3) << "trial " << t;
  }
  ASSERT_GT(n, 25);
  EXPECT_GE(same, 0.9 * n);
  std::printf("mean iterations %.1f over %d fits; %d of %d pairs in one basin\n", its / (2.0 * n),
              2 * n, same, n);
}

// The speed settings (foot search stopped at 1e-5 px, plane re-seed only after 0.25 px of edge
// motion, foot searches started at the predicted slide, AVX2 normal equations) against the plain
// search (1e-7 px, re-seed after every step, no prediction, portable code), from the same start
// on exact and noisy bands with thin (grazing, b/a down to ~0.1) and rounder (b/a > 0.7) edge
// ellipses (the test scene shows the front half of the arm's cylinder: no face-on rings).
// Where both converge in one basin they must find the same optimum: 0.1 um / 2e-4 deg (the fit's
// own step tolerance; the bend asymmetry's flat valley), edge ellipse centres within 1e-3 px; on
// exact data the residuals stay within the foot tolerance of the plain search's.
TEST(BandFit, SpeedSettingsFindThePlainSearchOptimum) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(21);
  BandFitter fitter;
  BandFitParams fast, plain;
  plain.foot_tol_px = 1e-7;
  plain.reseed_px = 0;
  plain.predict_slide = false;
  plain.simd = false;
  int n = 0, same = 0, thin = 0, round = 0;
  double worst = 0;
  for (int t = 0; t < 60; ++t) {
    const BandModel truth = randomBand(rng, 40, 80, 0.025 * (t % 3));
    const double view = axisAngleDeg(truth.normal, cv::normalize(truth.center));
    std::vector<cv::Point2d> pts[2];
    const bool exact = t % 2 == 0;
    bandPoints(cam, truth, pts, exact ? 0 : 0.1, rng, exact ? 0 : 0.05);
    if (pts[0].size() < 50 || pts[1].size() < 50)
      continue;
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const int side[2] = {-1, 1};
    const BandModel start = perturbed(truth, rng, 0.3, 0.035);
    BandFitResult a, b;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, fast, a)) << "trial " << t;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, plain, b)) << "trial " << t;
    ++n;
    if (exact) { // the foot tolerance adds at most itself to a residual
      EXPECT_LT(a.rms_px, b.rms_px + fast.foot_tol_px) << "trial " << t;
    }
    if (a.iterations >= fast.iterations || b.iterations >= plain.iterations ||
        std::abs(a.rms_px - b.rms_px) > 0.1 * std::min(a.rms_px, b.rms_px) + 1e-4) {
      std::printf("trial %d: iterations %d / %d, rms %.4g / %.4g px\n", t, a.iterations,
                  b.iterations, a.rms_px, b.rms_px);
      continue; // not converged or different basins
    }
    ++same;
    thin += view > 75;  // b/a < 0.26
    round += view < 45; // b/a > 0.7
    const double dc = cv::norm(a.model.center - b.model.center);
    worst = std::max(worst, dc);
    EXPECT_LT(dc, 1e-4) << "trial " << t;
    // 2e-4 deg: along the bend asymmetry's flat valley (0.005 rad prior) the two stop up to
    // 1.2e-4 deg apart (1e-4 with the former 0.0025 rad prior).
    EXPECT_LT(axisAngleDeg(a.model.normal, b.model.normal), 2e-4) << "trial " << t;
    for (int k = 0; k < 2; ++k)
      EXPECT_LT(centreErr(a.edges[k], b.edges[k]), 1e-3) << "trial " << t;
  }
  ASSERT_GT(n, 40);
  EXPECT_GE(same, 0.9 * n);
  EXPECT_GT(thin, 0);
  EXPECT_GT(round, 0);
  std::printf("%d of %d fits at the same optimum (%d thin, %d round), largest centre "
              "difference %.2g mm\n",
              same, n, thin, round, worst);
}

// The AVX2 normal equations (4 points at a time) and the portable ones give the same fit up to
// rounding: the same iterations, the same optimum.
TEST(BandFit, SimdAndPortableNormalEquationsAgree) {
  int compared = 0;
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(23);
  BandFitter fitter;
  BandFitParams avx, portable;
  portable.simd = false;
  for (int t = 0; t < 20; ++t) {
    const BandModel truth = randomBand(rng, 40, 80, 0.025 * (t % 3));
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, pts, 0.1, rng, 0.05);
    if (pts[0].size() < 50 || pts[1].size() < 50)
      continue;
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const int side[2] = {-1, 1};
    const BandModel start = perturbed(truth, rng, 0.3, 0.035);
    BandFitResult a, b;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, avx, a));
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, portable, b));
    if (a.iterations >= avx.iterations || b.iterations >= portable.iterations)
      continue;
    EXPECT_LT(cv::norm(a.model.center - b.model.center), 1e-4) << "trial " << t;
    EXPECT_LT(axisAngleDeg(a.model.normal, b.model.normal), 1e-4) << "trial " << t;
    // The same steps up to rounding (the 4-points-at-a-time sums, fused multiply-adds): the
    // same iteration count, costs within 1e-6 (both stop at steps < 0.1 um, not at one point).
    EXPECT_EQ(a.iterations, b.iterations) << "trial " << t;
    EXPECT_NEAR(a.cost, b.cost, 1e-6 * b.cost) << "trial " << t;
    EXPECT_NEAR(a.rms_px, b.rms_px, 1e-6) << "trial " << t;
    ++compared;
  }
  EXPECT_GE(compared, 10);
}

// The AVX2 foot-point search (4 points at a time, lanes that need the step halving handed to the
// scalar steps) gives the portable search's fit bit for bit: every model component, cost, rms
// and iteration count equal. Thin (grazing) and round bands, exact and noisy points with
// outliers, starts close to and far from the optimum (far starts halve steps near the tips of
// thin ellipses), two-edge and one-edge fits, edges whose point counts are not multiples of 4.
TEST(BandFit, SimdFootSearchIsBitIdenticalToPortable) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(29);
  BandFitter fitter;
  BandFitParams vec, portable;
  vec.simd = portable.simd = false; // the normal equations the same on both sides
  portable.simd_foot = false;
  int fits = 0;
  for (int t = 0; t < 40; ++t) {
    const BandModel truth = randomBand(rng, 40, 120, 0.025 * (t % 3));
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, pts, t % 2 ? 0.1 : 0, rng, t % 2 ? 0.05 : 0);
    if (pts[0].size() < 20 || pts[1].size() < 20)
      continue;
    pts[0].resize(pts[0].size() - t % 4); // tails of 0-3 points
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const std::vector<cv::Point2d> *one[2] = {&pts[0], nullptr};
    const int side[2] = {-1, 1};
    const BandModel start = perturbed(truth, rng, t % 4 < 2 ? 0.3 : 2.0, t % 4 < 2 ? 0.035 : 0.2);
    for (int edges = 1; edges <= 2; ++edges) {
      BandFitResult a, b;
      const bool oa = fitter.fit(edges == 2 ? pp : one, side, cam, kR, kW, start, vec, a);
      const bool ob = fitter.fit(edges == 2 ? pp : one, side, cam, kR, kW, start, portable, b);
      ASSERT_EQ(oa, ob) << "trial " << t << " edges " << edges;
      if (!oa)
        continue;
      ++fits;
      for (int q = 0; q < 3; ++q) {
        EXPECT_EQ(a.model.center[q], b.model.center[q]) << "trial " << t;
        EXPECT_EQ(a.model.normal[q], b.model.normal[q]) << "trial " << t;
        EXPECT_EQ(a.model.half_bend[q], b.model.half_bend[q]) << "trial " << t;
        EXPECT_EQ(a.model.bend_asym[q], b.model.bend_asym[q]) << "trial " << t;
      }
      EXPECT_EQ(a.cost, b.cost) << "trial " << t;
      EXPECT_EQ(a.rms_px, b.rms_px) << "trial " << t;
      EXPECT_EQ(a.inlier_ratio, b.inlier_ratio) << "trial " << t;
      EXPECT_EQ(a.iterations, b.iterations) << "trial " << t;
    }
  }
  EXPECT_GT(fits, 40);
}

// A band on a connector between pieces of different curvature (the synthetic arm's rings: a
// straight mount or segment on one side, a bent segment on the other). Exact half arcs: the
// symmetric bend model cannot follow them (its normal is off by about half the difference of
// the halves' bends, as on the benchmark's arm scenes), the asymmetric one fits them exactly.
TEST(BandFit, AsymmetricBendOfAConnectorIsFittedExactly) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(23);
  BandFitter fitter;
  BandFitParams sym, asym;
  sym.bend_asym_prior_rad = 0;
  asym.bend_asym_prior_rad = 1.0; // weak: exactness of the model, not of the prior
  int n = 0;
  double symNormal = 0, symEdge = 0, asymNormal = 0, asymEdge = 0;
  for (int t = 0; t < 30; ++t) {
    BandModel truth = randomBand(rng, 40, 80, 0.012);
    // Base half straight, tip half bent by 0.024 rad (curvature 0.016 / mm over 1.5 mm).
    truth.bend_asym = truth.half_bend;
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, pts, 0, rng);
    if (pts[0].size() < 50 || pts[1].size() < 50)
      continue;
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const int side[2] = {-1, 1};
    const BandModel start = perturbed(truth, rng, 0.3, 0.035);
    BandFitResult rs, ra;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, sym, rs)) << "trial " << t;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, asym, ra)) << "trial " << t;
    ++n;
    // Exact data, but the bend asymmetry is a weakly determined direction: the fit stops on a
    // flat valley floor a little short of the truth in a few trials.
    EXPECT_LT(cv::norm(ra.model.center - truth.center), 0.01) << "trial " << t;
    EXPECT_LT(axisAngleDeg(ra.model.normal, truth.normal), 0.3) << "trial " << t;
    asymNormal += std::pow(axisAngleDeg(ra.model.normal, truth.normal), 2);
    symNormal += std::pow(axisAngleDeg(rs.model.normal, truth.normal), 2);
    for (int k = 0; k < 2; ++k) {
      cv::Vec3d c, nk;
      bandEdgeCircle(truth, kW, k == 0 ? -1 : 1, c, nk);
      Ellipse e;
      ASSERT_TRUE(projectCircle(cam, c, nk, kR, e));
      EXPECT_LT(centreErr(ra.edges[k], e), 0.03) << "trial " << t;
      asymEdge += std::pow(centreErr(ra.edges[k], e), 2);
      symEdge += std::pow(centreErr(rs.edges[k], e), 2);
    }
  }
  EXPECT_GT(n, 20);
  std::printf("exact connector arcs, normal / edge-centre RMS: symmetric model %.3f deg / %.3f px, "
              "asymmetric %.3f deg / %.4f px\n",
              std::sqrt(symNormal / n), std::sqrt(symEdge / (2 * n)), std::sqrt(asymNormal / n),
              std::sqrt(asymEdge / (2 * n)));
  EXPECT_LT(std::sqrt(asymNormal / n), 0.1);
  EXPECT_LT(std::sqrt(asymEdge / (2 * n)), 0.01);
  // The case is one the symmetric model gets wrong (so that the test above means something).
  EXPECT_GT(std::sqrt(symNormal / n), 0.3);
  EXPECT_GT(std::sqrt(symEdge / (2 * n)), 0.1);
}

// The contrast weights (BandFitParams::contrast_weight_power): a mid-level crossing's position
// noise is the image noise over the profile's slope, so where the band is dim (grazing light at
// the ends of a half arc, the tube's outline) its points are noisier. Here the contrast falls
// from 1 in the middle of each half arc to 0.2 at its ends and each point's noise is 0.06 px /
// contrast (0.3 px at the ends, as the benchmark measures next to the outline): the weighted fit
// must be clearly better than equal weights (maximum likelihood against least squares), and
// without contrasts (or with a contrast vector that does not match its edge) it must be the
// equal-weight fit exactly.
TEST(BandFit, ContrastWeightsFollowTheEdgeLocatorsNoise) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(11);
  std::normal_distribution<double> N(0, 1);
  BandFitter fitter;
  BandFitParams weighted, equal;
  weighted.contrast_weight_power = 2; // the default is 0 (equal weights)
  equal.contrast_weight_power = 0;
  double se[2] = {0, 0}, sc[2] = {0, 0};
  int n = 0, ne = 0;
  for (int t = 0; t < 60; ++t) {
    const BandModel truth = randomBand(rng, 50, 80, 0.025 * (t % 3));
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, pts, 0, rng);
    if (pts[0].size() < 50 || pts[1].size() < 50)
      continue;
    std::vector<float> con[2];
    for (int k = 0; k < 2; ++k) {
      const std::vector<cv::Point2d> exact = pts[k];
      const size_t m = exact.size();
      for (size_t i = 0; i < m; ++i) {
        // Along the point order (which starts at phase 0: where the visible half wraps round
        // it, the dim part lies mid-arc; the weighting is tested either way).
        const double s = static_cast<double>(i) / (m - 1);
        const double c = 0.2 + 0.8 * std::sin(CV_PI * s);
        const cv::Point2d tg = exact[std::min(m - 1, i + 1)] - exact[i > 0 ? i - 1 : 0];
        const cv::Point2d nrm(-tg.y / std::hypot(tg.x, tg.y), tg.x / std::hypot(tg.x, tg.y));
        pts[k][i] = exact[i] + (0.06 / c) * N(rng) * nrm;
        con[k].push_back(static_cast<float>(40 * c)); // greenness units: only ratios matter
      }
    }
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const std::vector<float> *cc[2] = {&con[0], &con[1]};
    const int side[2] = {-1, 1};
    const BandModel start = perturbed(truth, rng, 0.3, 0.035);
    BandFitResult r[2], plain, mismatched;
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, weighted, r[0], cc));
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, equal, r[1], cc));
    // No contrasts, or a vector of the wrong size: equal weights.
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, weighted, plain));
    std::vector<float> short_con(con[1].begin(), con[1].end() - 1);
    const std::vector<float> *bad[2] = {&con[0], &short_con};
    ASSERT_TRUE(fitter.fit(pp, side, cam, kR, kW, start, weighted, mismatched, bad));
    EXPECT_EQ(plain.model.center, r[1].model.center);
    EXPECT_EQ(mismatched.model.center, r[1].model.center);
    ++n;
    for (int w = 0; w < 2; ++w) {
      sc[w] += std::pow(cv::norm(r[w].model.center - truth.center), 2);
      for (int k = 0; k < 2; ++k) {
        cv::Vec3d c, nk;
        bandEdgeCircle(truth, kW, k == 0 ? -1 : 1, c, nk);
        Ellipse e;
        ASSERT_TRUE(projectCircle(cam, c, nk, kR, e));
        se[w] += std::pow(centreErr(r[w].edges[k], e), 2);
        ne += w == 0;
      }
    }
  }
  ASSERT_GT(n, 40);
  const double e_w = std::sqrt(se[0] / ne), e_eq = std::sqrt(se[1] / ne);
  const double c_w = std::sqrt(sc[0] / n), c_eq = std::sqrt(sc[1] / n);
  std::printf("edge centre RMS weighted %.3f px, equal %.3f px; 3-D centre %.4f / %.4f mm\n", e_w,
              e_eq, c_w, c_eq);
  EXPECT_LT(e_w, 0.8 * e_eq);
  EXPECT_LT(c_w, 0.8 * c_eq);
}

// The weights themselves: (c / median)^power clamped to [min, max], in the fit's thinned order.
TEST(BandFit, ContrastWeightsAreNormalisedAndClamped) {
  std::vector<cv::Point2d> pts[2] = {std::vector<cv::Point2d>(5), std::vector<cv::Point2d>(3)};
  std::vector<float> con[2] = {{10, 20, 40, 80, 160}, {40, 40, 1}};
  const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
  const std::vector<float> *cc[2] = {&con[0], &con[1]};
  const bool use[2] = {true, true};
  BandFitParams p;
  p.contrast_weight_power = 2; // in [0.05, 4]
  std::vector<double> w;
  bandPointWeights(pp, use, cc, p, w);
  ASSERT_EQ(w.size(), 8u);
  // Median of {10, 20, 40, 80, 160, 40, 40, 1} (the upper of the two middle values): 40.
  const double expect[8] = {0.0625, 0.25, 1, 4, 4, 1, 1, 0.05};
  for (int i = 0; i < 8; ++i)
    EXPECT_NEAR(w[i], expect[i], 1e-12) << i;
  const bool only1[2] = {false, true};
  bandPointWeights(pp, only1, cc, p, w);
  ASSERT_EQ(w.size(), 3u);
  EXPECT_NEAR(w[0], 1, 1e-12); // median of edge 1 alone: 40
  EXPECT_NEAR(w[2], 0.05, 1e-12);
  p.contrast_weight_power = 0;
  bandPointWeights(pp, use, cc, p, w);
  for (double v : w)
    EXPECT_EQ(v, 1.0);
}

// The image distance of an edge point from the tube's outline: a ring of radius 7.5 mm in the
// plane x = 5 mm, centred at z = 60 mm, its axis across the view. At its point nearest the camera
// (t = -90 deg, X = (5, 0, 52.5)) the surface normal (0, 0, -1) makes cos mu = 52.5 / |X| with
// the ray, and the distance is R (1 - sqrt(1 - mu^2)) fx / 52.5; at the outline (the normal
// perpendicular to the ray: R + 60 sin t = 0) it is 0, and between it grows monotonically; on
// the far half, facing away, it is 0.
TEST(BandFit, EdgeOutlineDistanceIsZeroOnTheOutline) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 80);
  const double R = 7.5;
  const cv::Vec3d c(5, 0, 60), n(1, 0, 0);
  auto at = [&](double t) {
    const cv::Vec3d X(5, R * std::cos(t), 60 + R * std::sin(t));
    const cv::Point2d p(cam.fx * X[0] / X[2] + cam.cx + 0.5, cam.fy * X[1] / X[2] + cam.cy + 0.5);
    return edgeOutlineDistancePx(cam, c, n, R, p);
  };
  const double t_front = -CV_PI / 2, t_outline = -std::asin(R / 60);
  const double mu = 52.5 / std::hypot(5.0, 52.5);
  const double front = R * (1 - std::sqrt(1 - mu * mu)) * cam.fx / 52.5;
  EXPECT_NEAR(at(t_front), front, 1e-6 * front);
  EXPECT_NEAR(at(t_outline), 0, 1e-6);
  double last = at(t_outline);
  for (double t = t_outline - 0.05; t > t_front; t -= 0.05) {
    const double d = at(t);
    EXPECT_GT(d, last) << t;
    last = d;
  }
  EXPECT_NEAR(at(CV_PI / 2), 0, 1e-9); // the far half faces away
}
