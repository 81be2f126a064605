// The centre covariance (center_covariance.h) against the empirical scatter of the fitted
// centre over many noise draws of synthetic edge points with known noise: independent noise,
// noise correlated along the edge, and a random offset of each whole edge. The predicted
// standard deviation along each principal axis of the predicted covariance must match the
// empirical one within 0.7-1.4 (the check is shown to fail for a covariance off by 2x in std),
// and the mean NEES must be near 3.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ring/band_fit.h"
#include "ring/center_covariance.h"
#include "ring/circle_pose.h"
#include "ring/ellipse_fit.h"
#include "ring/ring_detector.h"
#include "ring_scene.h"

using namespace sf::ring;

namespace {

const double kR = 7.0, kW = 3.0;

struct Noise {
  double sigma = 0.15;  // px, per point, along the curve normal
  int smooth = 1;       // moving average over this many neighbouring points (correlation)
  double offset = 0.0;  // px, 1-sigma offset of each whole edge along its normal
  double arc_deg = 180; // visible arc centred on the side facing the camera
};

// Points on the camera-facing part of each edge circle, noise along the image normal.
void bandPoints(const sf::CameraModel &cam, const BandModel &m, const Noise &nz,
                std::vector<cv::Point2d> pts[2], std::mt19937 &rng, int edges = 2) {
  std::normal_distribution<double> N(0, 1);
  for (int k = 0; k < 2; ++k) {
    pts[k].clear();
    if (k >= edges)
      continue;
    cv::Vec3d c, n;
    bandEdgeCircle(m, kW, k == 0 ? -1 : 1, c, n);
    // Phase 0 points at the camera (the visible half of the cylinder's band).
    cv::Vec3d u = -c + c.dot(n) * n;
    u = cv::normalize(u);
    const cv::Vec3d v = n.cross(u);
    std::vector<double> raw;
    std::vector<cv::Point2d> p0, nrm;
    for (int i = 0; i < 720; ++i) {
      const double a = CV_PI / 180 * (-0.5 * nz.arc_deg + nz.arc_deg * i / 720.0);
      const cv::Point2d p = projectUndistorted(cam, c + kR * (std::cos(a) * u + std::sin(a) * v));
      const cv::Point2d p2 =
          projectUndistorted(cam, c + kR * (std::cos(a + 1e-4) * u + std::sin(a + 1e-4) * v));
      cv::Point2d t = p2 - p;
      t *= 1.0 / std::hypot(t.x, t.y);
      p0.push_back(p);
      nrm.push_back(cv::Point2d(-t.y, t.x));
      raw.push_back(N(rng));
    }
    // Moving average, rescaled to keep the per-point sigma.
    const int h = nz.smooth / 2;
    const double off = nz.offset * N(rng);
    for (size_t i = 0; i < p0.size(); ++i) {
      double s = 0;
      int cnt = 0;
      for (int j = -h; j <= h; ++j)
        if (i + j < raw.size()) {
          s += raw[i + j];
          ++cnt;
        }
      const double d = nz.sigma * s / std::sqrt(static_cast<double>(cnt)) + off;
      pts[k].push_back(p0[i] + d * nrm[i]);
    }
  }
}

BandModel testBand(double z, double view_deg, double bend) {
  BandModel m;
  m.center = cv::Vec3d(6, -4, z);
  const cv::Vec3d ray = cv::normalize(m.center);
  const cv::Vec3d side = cv::normalize(ray.cross(cv::Vec3d(0, 1, 0)));
  const double a = view_deg * CV_PI / 180;
  m.normal = cv::normalize(std::cos(a) * ray + std::sin(a) * side);
  m.half_bend = bend * cv::normalize(m.normal.cross(ray));
  return m;
}

// Empirical / predicted std along the principal axes of the predicted covariance.
cv::Vec3d stdRatios(const std::vector<cv::Vec3d> &err, const cv::Matx33d &pred) {
  cv::Mat ev, evec;
  cv::eigen(cv::Mat(pred), ev, evec);
  cv::Vec3d r;
  for (int a = 0; a < 3; ++a) {
    const cv::Vec3d dir(evec.at<double>(a, 0), evec.at<double>(a, 1), evec.at<double>(a, 2));
    double s2 = 0;
    for (const auto &e : err)
      s2 += std::pow(e.dot(dir), 2);
    r[a] = std::sqrt(s2 / err.size()) / std::sqrt(ev.at<double>(a));
  }
  return r;
}

bool within(const cv::Vec3d &r, double lo, double hi) {
  return r[0] >= lo && r[0] <= hi && r[1] >= lo && r[1] <= hi && r[2] >= lo && r[2] <= hi;
}

struct Result {
  cv::Vec3d ratio;
  double nees = 0, tau = 0;
  int n = 0;
  cv::Matx33d mean_cov;
};

// Band fit: many draws, errors against the truth, mean predicted covariance, mean NEES.
Result runBandFit(const BandModel &truth, const Noise &nz, const CovarianceParams &cp, int draws,
                  unsigned seed, const BandFitParams &p = BandFitParams(),
                  const BandFitParams *cov_p = nullptr) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  std::mt19937 rng(seed);
  BandFitter fitter;
  CenterCovarianceEstimator est;
  Result res;
  res.mean_cov = cv::Matx33d::zeros();
  std::vector<cv::Vec3d> err;
  for (int t = 0; t < draws; ++t) {
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, nz, pts, rng);
    const std::vector<cv::Point2d> *pp[2] = {&pts[0], &pts[1]};
    const int side[2] = {-1, 1};
    BandModel start = truth;
    start.center += cv::Vec3d(0.2, -0.1, 0.3);
    start.half_bend = cv::Vec3d(0, 0, 0);
    start.bend_asym = cv::Vec3d(0, 0, 0);
    BandFitResult r;
    if (!fitter.fit(pp, side, cam, kR, kW, start, p, r))
      continue;
    CenterCovariance c;
    if (!est.bandFit(pp, cam, kR, kW, r, cov_p ? *cov_p : p, cp, c))
      continue;
    const cv::Vec3d e = r.model.center - truth.center;
    err.push_back(e);
    res.mean_cov += c.cov;
    res.nees += (e.t() * c.cov.inv(cv::DECOMP_CHOLESKY) * e)(0);
    res.tau += c.tau;
  }
  res.n = static_cast<int>(err.size());
  if (res.n == 0)
    return res;
  res.mean_cov *= 1.0 / res.n;
  res.nees /= res.n;
  res.tau /= res.n;
  res.ratio = stdRatios(err, res.mean_cov);
  return res;
}

// The model alone: no measured calibration factor, no edge offsets.
CovarianceParams noOffset() {
  CovarianceParams cp;
  cp.calibration = 1;
  cp.edge_offset_px = 0;
  return cp;
}

} // namespace

TEST(CenterCovariance, BandFitIndependentNoise) {
  const BandModel truth = testBand(70, 55, 0.0);
  const Result r = runBandFit(truth, Noise(), noOffset(), 250, 1);
  ASSERT_GE(r.n, 240);
  std::printf("independent noise: std ratios %.2f %.2f %.2f, mean NEES %.2f, tau %.2f\n",
              r.ratio[0], r.ratio[1], r.ratio[2], r.nees, r.tau);
  EXPECT_TRUE(within(r.ratio, 0.7, 1.4)) << r.ratio;
  EXPECT_NEAR(r.nees, 3.0, 0.9);
  EXPECT_LT(r.tau, 1.3); // nothing to inflate
  // The check has teeth: the same errors against a covariance off by 2x in std fail it.
  EXPECT_FALSE(within(r.ratio * 0.5, 0.7, 1.4));
  EXPECT_FALSE(within(r.ratio * 2.0, 0.7, 1.4));
}

TEST(CenterCovariance, BandFitBentBandFarAndGrazing) {
  // Far (the tip ring's distance) and a grazing view, bent band: prior and marginalisation.
  for (const auto &cfg : {std::make_pair(170.0, 30.0), std::make_pair(60.0, 78.0)}) {
    const BandModel truth = testBand(cfg.first, cfg.second, 0.03);
    const Result r = runBandFit(truth, Noise(), noOffset(), 200, 2);
    ASSERT_GE(r.n, 190);
    std::printf("z %.0f view %.0f: std ratios %.2f %.2f %.2f, mean NEES %.2f\n", cfg.first,
                cfg.second, r.ratio[0], r.ratio[1], r.ratio[2], r.nees);
    EXPECT_TRUE(within(r.ratio, 0.7, 1.4)) << r.ratio;
    EXPECT_NEAR(r.nees, 3.0, 1.0);
  }
}

TEST(CenterCovariance, BendAsymmetryUncertaintyIsCounted) {
  // A connector band whose halves bend differently (0.02 rad half-bend, 0.01 rad asymmetry),
  // 120-deg arcs seen 30 deg off the axis, fitted with a loose asymmetry prior (0.05 rad): the
  // asymmetry is then weakly determined and trades against the normal, which moves the centre.
  // The covariance over all 9 fitted parameters matches the scatter; the former one over
  // centre, normal and half-bend only (computed here by giving the estimator no asymmetry
  // prior, i.e. the asymmetry held fixed) is too small by ~2x in std (NEES ~12).
  BandModel truth = testBand(60, 30, 0.02);
  truth.bend_asym = 0.01 * cv::normalize(truth.normal.cross(cv::Vec3d(1, 0, 0)));
  BandFitParams p;
  p.bend_asym_prior_rad = 0.05;
  Noise nz;
  nz.arc_deg = 120;
  const Result r = runBandFit(truth, nz, noOffset(), 250, 7, p);
  BandFitParams p7 = p;
  p7.bend_asym_prior_rad = 0;
  const Result r7 = runBandFit(truth, nz, noOffset(), 250, 7, p, &p7);
  ASSERT_GE(r.n, 240);
  ASSERT_EQ(r7.n, r.n);
  std::printf("bend asymmetry: std ratios %.2f %.2f %.2f, mean NEES %.2f; "
              "without it: %.2f %.2f %.2f, %.2f\n",
              r.ratio[0], r.ratio[1], r.ratio[2], r.nees, r7.ratio[0], r7.ratio[1], r7.ratio[2],
              r7.nees);
  EXPECT_TRUE(within(r.ratio, 0.7, 1.4)) << r.ratio;
  EXPECT_NEAR(r.nees, 3.0, 0.9);
  EXPECT_FALSE(within(r7.ratio, 0.7, 1.4)) << r7.ratio;
  EXPECT_GT(r7.nees, 6.0);
}

TEST(CenterCovariance, CorrelatedNoiseIsCountedByTau) {
  Noise nz;
  nz.smooth = 15;
  const BandModel truth = testBand(70, 55, 0.0);
  const Result r = runBandFit(truth, nz, noOffset(), 250, 3);
  ASSERT_GE(r.n, 240);
  std::printf("correlated noise: std ratios %.2f %.2f %.2f, mean NEES %.2f, tau %.2f\n", r.ratio[0],
              r.ratio[1], r.ratio[2], r.nees, r.tau);
  EXPECT_GT(r.tau, 3.0); // 15-point average, thinned 360 -> 200 points
  EXPECT_TRUE(within(r.ratio, 0.7, 1.4)) << r.ratio;
}

TEST(CenterCovariance, EdgeOffsetsAreCountedBySystematicTerm) {
  Noise nz;
  nz.sigma = 0.05;
  nz.offset = 0.2;
  const BandModel truth = testBand(120, 40, 0.0);
  CovarianceParams cp;
  cp.calibration = 1;
  cp.edge_offset_px = 0.2;
  const Result r = runBandFit(truth, nz, cp, 250, 4);
  ASSERT_GE(r.n, 240);
  std::printf("edge offsets: std ratios %.2f %.2f %.2f, mean NEES %.2f\n", r.ratio[0], r.ratio[1],
              r.ratio[2], r.nees);
  EXPECT_TRUE(within(r.ratio, 0.7, 1.4)) << r.ratio;
  // Without the systematic term the same errors are far beyond the prediction.
  const Result r0 = runBandFit(truth, nz, noOffset(), 60, 4);
  EXPECT_GT(r0.nees, 10.0);
}

TEST(CenterCovariance, ClosedFormMatchesScatter) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  const BandModel truth = testBand(80, 45, 0.0);
  std::mt19937 rng(5);
  Noise nz;
  nz.arc_deg = 240;
  CenterCovarianceEstimator est;
  const CovarianceParams cp = noOffset();
  std::vector<cv::Vec3d> err;
  cv::Matx33d mean = cv::Matx33d::zeros();
  double nees = 0;
  cv::Vec3d c0, n0;
  bandEdgeCircle(truth, kW, -1, c0, n0);
  Ellipse e0;
  ASSERT_TRUE(projectCircle(cam, c0, n0, kR, e0));
  for (int t = 0; t < 250; ++t) {
    std::vector<cv::Point2d> pts[2];
    bandPoints(cam, truth, nz, pts, rng, 1);
    GeometricResult g;
    if (!refineEllipseGeometric(pts[0], e0, GeometricParams(), g))
      continue;
    CirclePose sol[2];
    ASSERT_EQ(circlePosesFromEllipse(g.ellipse, cam, kR, sol), 2);
    const int b = axisAngleDeg(sol[0].normal, n0) <= axisAngleDeg(sol[1].normal, n0) ? 0 : 1;
    CenterCovariance c;
    if (!est.closedForm(pts[0], g.ellipse, cam, kR, n0, 0.0, cp, c))
      continue;
    const cv::Vec3d e = sol[b].center - c0;
    err.push_back(e);
    mean += c.cov;
    nees += (e.t() * c.cov.inv(cv::DECOMP_CHOLESKY) * e)(0);
  }
  ASSERT_GE(err.size(), 240u);
  mean *= 1.0 / err.size();
  nees /= err.size();
  const cv::Vec3d r = stdRatios(err, mean);
  std::printf("closed form: std ratios %.2f %.2f %.2f, mean NEES %.2f\n", r[0], r[1], r[2], nees);
  EXPECT_TRUE(within(r, 0.7, 1.4)) << r;
  EXPECT_NEAR(nees, 3.0, 0.9);
}

TEST(CenterCovariance, BranchRuleAndBadInput) {
  CovarianceParams cp;
  EXPECT_TRUE(branchesSeparated(1.0, 5.0, 0, cp));
  EXPECT_FALSE(branchesSeparated(1.0, 2.0, 0, cp));
  EXPECT_FALSE(branchesSeparated(5.0, 1.0, 30, cp)); // chosen against the costs
  EXPECT_TRUE(branchesSeparated(-1, -1, 25, cp));
  EXPECT_FALSE(branchesSeparated(1.0, -1, 5, cp));
  const cv::Matx33d c = branchInflation(cv::Matx33d::eye() * 0.01, {0, 0, 100}, {0, 0, 104}, cp);
  EXPECT_NEAR(c(2, 2), 0.01 + 0.5 * 16, 1e-9);
  EXPECT_NEAR(c(0, 0), 0.01, 1e-12);

  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 70);
  CenterCovarianceEstimator est;
  CenterCovariance out;
  BandFitResult notOk;
  std::vector<cv::Point2d> few(3, cv::Point2d(10, 10));
  const std::vector<cv::Point2d> *pp[2] = {&few, nullptr};
  EXPECT_FALSE(est.bandFit(pp, cam, kR, kW, notOk, BandFitParams(), cp, out));
  EXPECT_FALSE(out.ok);
  Ellipse e;
  e.cx = 100;
  e.cy = 100;
  e.a = 30;
  e.b = 20;
  EXPECT_FALSE(est.closedForm(few, e, cam, kR, {0, 0, 1}, 0, cp, out));
  std::vector<cv::Point2d> nanPts(40, cv::Point2d(NAN, NAN));
  EXPECT_FALSE(est.closedForm(nanPts, e, cam, kR, {0, 0, 1}, 0, cp, out));
  sf::CameraModel bad;
  EXPECT_FALSE(est.closedForm(nanPts, e, bad, kR, {0, 0, 1}, 0, cp, out));
  cp.enabled = false;
  EXPECT_FALSE(est.closedForm(nanPts, e, cam, kR, {0, 0, 1}, 0, cp, out));
}

// The detector fills the covariance on the band-fit and the closed-form (band fit off) paths,
// inflated ones contain the branch spread, and none when disabled. Rendered scene. (The
// one-edge path, min_edges 1, uses the same closedForm as ClosedFormMatchesScatter.)
TEST(CenterCovariance, DetectorFillsItOnEveryPath) {
  sftest::SceneParams p;
  p.cam = sf::CameraModel::fromFov(1280, 720, 80);
  p.seed = 21;
  p.rings = sftest::armRings({-24, 3.5, 54}, {1, 0.12, 0.3}, 3, 20, 11, {0.1, 0.3, 1});
  const cv::Mat rgb = sftest::renderScene(p, nullptr);
  const ImageView view = sftest::packedView(rgb, PixelLayout::RGB);
  auto check = [&](const RingDetectorParams &rp, const char *what) {
    RingDetector rd;
    rd.setCamera(&p.cam);
    rd.setParams(rp);
    std::vector<RingDetection> det;
    rd.detect(view, det);
    ASSERT_GE(det.size(), 2u) << what;
    for (const auto &d : det) {
      ASSERT_TRUE(d.has_pose) << what;
      EXPECT_TRUE(d.has_cov) << what;
      cv::Vec3d ev;
      cv::eigen(cv::Mat(d.center_cov), ev);
      EXPECT_GT(ev[2], 0) << what;
      EXPECT_LT(std::sqrt(ev[0]), 10.0) << what;
      // Inflated ones contain the branch spread.
      if (d.branch_inflated) {
        const cv::Vec3d dd = d.center - d.alt_center;
        EXPECT_GE((dd.t() * d.center_cov * dd)(0), 0.49 * std::pow(dd.dot(dd), 2)) << what;
      }
    }
  };
  RingDetectorParams rp;
  rp.ring_diameter_mm = p.ring_diameter;
  rp.band_width_mm = p.band_width;
  check(rp, "band fit");
  rp.band_refine = false;
  check(rp, "closed form");
  rp.covariance.enabled = false;
  RingDetector rd;
  rd.setCamera(&p.cam);
  rd.setParams(rp);
  std::vector<RingDetection> det;
  rd.detect(view, det);
  for (const auto &d : det)
    EXPECT_FALSE(d.has_cov);
}
