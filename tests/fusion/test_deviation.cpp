/* Unit tests of src/fusion: the warning-level map, smoothing and hysteresis, the comparison with
 * the control model, the backbone spline and the centre-line agreement. */
#include <gtest/gtest.h>

#include "fusion/backbone_spline.h"
#include "fusion/deviation.h"

#include <cmath>
#include <cstdio>
#include <random>

using namespace sf::fusion;
using Eigen::Vector3d;

static constexpr int64_t MS = 1000000;

TEST(WarningLevel, MonotoneMap) {
  EXPECT_DOUBLE_EQ(warningLevel(0, 2, 4), 0.0);
  EXPECT_DOUBLE_EQ(warningLevel(2, 2, 4), 0.0);
  EXPECT_DOUBLE_EQ(warningLevel(3, 2, 4), 0.5);
  EXPECT_DOUBLE_EQ(warningLevel(4, 2, 4), 1.0);
  EXPECT_DOUBLE_EQ(warningLevel(40, 2, 4), 1.0);
  EXPECT_DOUBLE_EQ(warningLevel(3.9, 4, 4), 0.0); /* degenerate: a step */
  EXPECT_DOUBLE_EQ(warningLevel(4, 4, 4), 1.0);
  EXPECT_DOUBLE_EQ(warningLevel(NAN, 2, 4), -1.0);
  double prev = -1;
  for (double d = 0; d < 10; d += 0.01) {
    const double l = warningLevel(d, 2, 4);
    EXPECT_GE(l, prev);
    EXPECT_GE(l, 0.0);
    EXPECT_LE(l, 1.0);
    prev = l;
  }
}

static std::vector<Decision> runSeries(const std::vector<double> &dev, const WarningParams &p) {
  WarningState s;
  std::vector<Decision> out;
  for (double d : dev)
    out.push_back(s.update(d >= 0, d, p));
  return out;
}

TEST(WarningState, StepSmoothingHysteresis) {
  WarningParams p;
  p.acceptable_mm = 2;
  p.unacceptable_mm = 4;
  std::vector<double> series(40, 0.3);
  for (int k = 10; k < 20; ++k)
    series[k] = 5.3; /* a 5 mm deviation from frame 10 to 19 */
  auto d = runSeries(series, p);
  EXPECT_EQ(d[9].status, WarningStatus::Ok);
  EXPECT_EQ(d[10].status, WarningStatus::Alarm); /* at frame k */
  EXPECT_TRUE(d[10].entered_alarm);
  EXPECT_DOUBLE_EQ(d[10].level, 1.0);
  EXPECT_EQ(d[20].status, WarningStatus::Ok);
  EXPECT_TRUE(d[20].left_alarm);
  p.smoothing = 3;
  d = runSeries(series, p);
  EXPECT_EQ(d[10].status, WarningStatus::Ok);
  EXPECT_EQ(d[11].status, WarningStatus::Alarm); /* no later than k + 1 */
  EXPECT_EQ(d[21].status, WarningStatus::Ok);
  /* a single outlier frame does not flip the alarm with smoothing 3 */
  std::vector<double> spike(20, 0.3);
  spike[7] = 9;
  for (const auto &x : runSeries(spike, p))
    EXPECT_NE(x.status, WarningStatus::Alarm);
  p.smoothing = 1;
  EXPECT_EQ(runSeries(spike, p)[7].status, WarningStatus::Alarm);
  /* hysteresis: 3.8 after 4.5 stays alarm with 0.5 mm hysteresis, 3.4 leaves */
  p.hysteresis_mm = 0.5;
  d = runSeries({1.0, 4.5, 3.8, 3.6, 3.4, 1.8, 1.6, 1.4}, p);
  EXPECT_EQ(d[1].status, WarningStatus::Alarm);
  EXPECT_EQ(d[2].status, WarningStatus::Alarm);
  EXPECT_EQ(d[3].status, WarningStatus::Alarm);
  EXPECT_EQ(d[4].status, WarningStatus::Warning);
  EXPECT_EQ(d[5].status, WarningStatus::Warning); /* 1.8 > 2 - 0.5 */
  EXPECT_EQ(d[7].status, WarningStatus::Ok);
  /* missing data: unknown, level -1 (never 0) */
  d = runSeries({1.0, -1, 1.0}, p);
  EXPECT_EQ(d[1].status, WarningStatus::Unknown);
  EXPECT_DOUBLE_EQ(d[1].level, -1.0);
  EXPECT_EQ(d[2].status, WarningStatus::Ok);
}

/* Per-connector smoothing: frames of (index, deviation) pairs. */
static std::vector<Decision> runFrames(const std::vector<std::vector<std::pair<int, double>>> &fr,
                                       const WarningParams &p) {
  WarningState s;
  std::vector<Decision> out;
  for (const auto &f : fr) {
    std::vector<ConnectorDeviation> c;
    for (const auto &x : f) {
      ConnectorDeviation cd;
      cd.index = x.first;
      cd.deviation_mm = x.second;
      c.push_back(cd);
    }
    out.push_back(s.update(!c.empty(), c, p));
  }
  return out;
}

TEST(WarningState, SmoothingIsPerConnector) {
  WarningParams p;
  p.acceptable_mm = 2;
  p.unacceptable_mm = 4;
  p.smoothing = 3;
  /* one outlier frame on connector 0, the next frame one on connector 2: the median of the
   * per-frame worst (0.5, 6, 7, 0.5) would alarm; each connector on its own has one outlier */
  std::vector<std::vector<std::pair<int, double>>> fr;
  for (int k = 0; k < 12; ++k)
    fr.push_back({{0, 0.5}, {1, 0.4}, {2, 0.6}});
  fr[5][0].second = 6;
  fr[6][2].second = 7;
  auto d = runFrames(fr, p);
  for (size_t k = 0; k < d.size(); ++k) {
    EXPECT_NE(d[k].status, WarningStatus::Alarm) << "frame " << k;
    EXPECT_LE(d[k].smoothed_mm, 0.6 + 1e-12) << "frame " << k;
  }
  /* a real step on one connector is still seen one frame late */
  for (int k = 8; k < 12; ++k)
    fr[k][1].second = 5;
  d = runFrames(fr, p);
  EXPECT_EQ(d[8].status, WarningStatus::Ok);
  EXPECT_EQ(d[9].status, WarningStatus::Alarm);
  EXPECT_DOUBLE_EQ(d[9].smoothed_mm, 5.0);
  /* frames where a connector is not seen are skipped, not taken as 0: a connector at 5 mm seen
   * in every other frame keeps the alarm */
  fr.clear();
  for (int k = 0; k < 10; ++k) {
    fr.push_back({{0, 0.5}});
    if (k % 2 == 0)
      fr.back().push_back({2, 5.0});
  }
  d = runFrames(fr, p);
  for (size_t k = 2; k < d.size(); ++k)
    EXPECT_EQ(d[k].status, WarningStatus::Alarm) << "frame " << k;
  /* a connector unseen for N frames is forgotten */
  fr = {{{0, 0.5}, {2, 9}}, {{0, 0.5}, {2, 9}}, {{0, 0.5}}, {{0, 0.5}}, {{0, 0.5}}, {{0, 0.5}}};
  d = runFrames(fr, p);
  EXPECT_EQ(d[1].status, WarningStatus::Alarm);
  EXPECT_EQ(d[3].status, WarningStatus::Alarm); /* frames 1-3: 2 seen in frame 1, 9 mm */
  EXPECT_EQ(d[4].status, WarningStatus::Ok);    /* frames 2-4: 2 not seen */
}

static sf::tf::Pose at(double x, double y, double z) {
  sf::tf::Pose p;
  p.t = Vector3d(x, y, z);
  return p;
}

TEST(WarningState, UncertaintyMarginIsALowerConfidenceBound) {
  WarningParams p;
  p.acceptable_mm = 2;
  p.unacceptable_mm = 4;
  auto one = [&](double dev, double sigma) {
    WarningState s;
    ConnectorDeviation c;
    c.index = 2;
    c.deviation_mm = dev;
    c.sigma_mm = sigma;
    return s.update(true, std::vector<ConnectorDeviation>{c}, p);
  };
  /* off: the covariance is ignored */
  EXPECT_EQ(one(5.0, 1.0).status, WarningStatus::Alarm);
  p.uncertainty_k = 2;
  /* 5 mm read on a ring known to +-1 mm: at least 3 mm with ~98 %: a warning, not an alarm */
  Decision d = one(5.0, 1.0);
  EXPECT_EQ(d.status, WarningStatus::Warning);
  EXPECT_DOUBLE_EQ(d.smoothed_mm, 3.0);
  EXPECT_DOUBLE_EQ(d.level, 0.5);
  /* a well-measured ring loses little: still an alarm */
  EXPECT_EQ(one(5.0, 0.1).status, WarningStatus::Alarm);
  EXPECT_DOUBLE_EQ(one(5.0, 0.1).smoothed_mm, 4.8);
  /* never below 0, and no covariance (-1) means the deviation counts as read */
  EXPECT_DOUBLE_EQ(one(1.0, 1.5).smoothed_mm, 0.0);
  EXPECT_EQ(one(1.0, 1.5).status, WarningStatus::Ok);
  EXPECT_EQ(one(5.0, -1.0).status, WarningStatus::Alarm);
  /* k sigma >= unacceptable: the reading cannot tell ok from alarm; alone it is unknown */
  d = one(1.0, 2.0);
  EXPECT_EQ(d.status, WarningStatus::Unknown);
  EXPECT_TRUE(d.uninformative);
  EXPECT_DOUBLE_EQ(d.level, -1.0);
  /* ... and in a window it counts as not measured, not as 0: a deviated connector with two
   * uninformative frames in a row keeps the alarm (with 0 the median would say ok) */
  {
    WarningParams q = p;
    q.smoothing = 3;
    WarningState w;
    const double dev[5] = {5.05, 5.1, 7.91, 5.99, 5.17}, sig[5] = {0.27, 0.3, 42.3, 4.83, 0.27};
    for (int f = 0; f < 5; ++f) {
      ConnectorDeviation c;
      c.index = 2;
      c.deviation_mm = dev[f];
      c.sigma_mm = sig[f];
      d = w.update(true, std::vector<ConnectorDeviation>{c}, q);
      EXPECT_EQ(d.status, WarningStatus::Alarm) << "frame " << f;
    }
  }
  /* the bound enters the per-connector median: an uncertain connector does not hide a certain
   * one */
  WarningState s;
  std::vector<ConnectorDeviation> c(2);
  c[0].index = 0;
  c[0].deviation_mm = 4.5;
  c[0].sigma_mm = 0.05;
  c[1].index = 2;
  c[1].deviation_mm = 9.0;
  c[1].sigma_mm = 4.0;
  d = s.update(true, c, p);
  EXPECT_EQ(d.status, WarningStatus::Alarm);
  EXPECT_NEAR(d.smoothed_mm, 4.4, 1e-12);
}

TEST(Deviation, SigmaAlongTheDeviation) {
  /* a far ring: +-2 mm along the viewing ray (z here), +-0.1 mm across it */
  Eigen::Matrix3d cov = Eigen::Vector3d(0.01, 0.01, 4.0).asDiagonal();
  EXPECT_NEAR(sigmaAlong(cov, Vector3d(0, 0, 3)), 2.0, 1e-12);
  EXPECT_NEAR(sigmaAlong(cov, Vector3d(-3, 0, 0)), 0.1, 1e-12);
  EXPECT_NEAR(sigmaAlong(cov, Vector3d(1, 0, 1)), std::sqrt(0.5 * 0.01 + 0.5 * 4.0), 1e-12);
  EXPECT_NEAR(sigmaAlong(cov, Vector3d::Zero()), 2.0, 1e-12); /* no direction: the largest */
  Eigen::Matrix3d bad = cov;
  bad(2, 2) = -1; /* not a covariance */
  EXPECT_DOUBLE_EQ(sigmaAlong(bad, Vector3d(0, 0, 1)), -1.0);
  bad(2, 2) = NAN;
  EXPECT_DOUBLE_EQ(sigmaAlong(bad, Vector3d(0, 0, 1)), -1.0);

  ConnectorModel m;
  for (int i = 0; i <= 10; ++i)
    m.insert(0, i * 10 * MS, at(0, 0, 0), nullptr, true);
  std::vector<DetectedConnector> det(1);
  det[0].index = 0;
  det[0].center = Vector3d(0, 0, 5); /* 5 mm along the ray */
  sf::tf::LookupParams lp;
  Evaluation e = evaluateDeviation(det, m, 45 * MS, lp);
  ASSERT_EQ(e.connectors.size(), 1u);
  EXPECT_DOUBLE_EQ(e.connectors[0].sigma_mm, -1.0); /* no covariance given */
  det[0].has_cov = true;
  det[0].cov = cov;
  e = evaluateDeviation(det, m, 45 * MS, lp);
  ASSERT_EQ(e.connectors.size(), 1u);
  EXPECT_NEAR(e.connectors[0].sigma_mm, 2.0, 1e-12);
  EXPECT_NEAR(e.connectors[0].deviation_mm, 5.0, 1e-12); /* reported as measured */
}

TEST(Deviation, MatchesByIndexAndInterpolates) {
  ConnectorModel m;
  for (int i = 0; i <= 10; ++i) {
    m.insert(0, i * 10 * MS, at(0, 0, 0), nullptr, true);
    m.insert(1, i * 10 * MS, at(i * 1.0, 0, 40), nullptr, true); /* moving 100 mm/s in x */
    const Vector3d n(0, 1, 1);
    m.insert(2, i * 10 * MS, at(0, 0, 80), &n, true);
  }
  std::vector<DetectedConnector> det(4);
  det[0].index = 0;
  det[0].center = Vector3d(0, 3, 4); /* 5 mm off */
  det[1].index = 1;
  det[1].center = Vector3d(4.5, 0, 40); /* exactly the commanded position at 45 ms */
  det[2].index = 2;
  det[2].center = Vector3d(0, 0, 80);
  det[2].has_normal = true;
  det[2].normal = Vector3d(0, 0, 1);
  det[3].index = 7; /* the model has no connector 7 */
  det[3].center = Vector3d(1, 1, 1);
  sf::tf::LookupParams lp;
  Evaluation e = evaluateDeviation(det, m, 45 * MS, lp);
  ASSERT_TRUE(e.known);
  ASSERT_EQ(e.connectors.size(), 3u);
  EXPECT_NEAR(e.connectors[0].deviation_mm, 5.0, 1e-9);
  EXPECT_NEAR(e.connectors[1].deviation_mm, 0.0, 1e-9);
  EXPECT_NEAR(e.connectors[2].angle_deg, 45.0, 1e-6);
  EXPECT_DOUBLE_EQ(e.connectors[0].angle_deg, -1.0);
  EXPECT_EQ(e.worst_index, 0);
  EXPECT_NEAR(e.worst_mm, 5.0, 1e-9);
  ASSERT_EQ(e.unmatched.size(), 1u);
  EXPECT_NE(e.reason.find("index 7 unknown"), std::string::npos) << e.reason;
  /* NaN detection ignored; only unknown indices: unknown with reason */
  std::vector<DetectedConnector> bad(2);
  bad[0].index = 1;
  bad[0].center = Vector3d(NAN, 0, 0);
  bad[1].index = 9;
  e = evaluateDeviation(bad, m, 45 * MS, lp);
  EXPECT_FALSE(e.known);
  EXPECT_NE(e.reason.find("unknown to the control model"), std::string::npos) << e.reason;
  /* stale model */
  e = evaluateDeviation(det, m, 2000 * MS, lp);
  EXPECT_FALSE(e.known);
  EXPECT_NE(e.reason.find("stale"), std::string::npos) << e.reason;
  /* nothing detected */
  e = evaluateDeviation({}, m, 45 * MS, lp);
  EXPECT_FALSE(e.known);
  EXPECT_NE(e.reason.find("no registered ring"), std::string::npos);
  /* empty model */
  ConnectorModel empty;
  e = evaluateDeviation(det, empty, 45 * MS, lp);
  EXPECT_FALSE(e.known);
  /* validation */
  EXPECT_FALSE(m.insert(3, 0, at(NAN, 0, 0), nullptr, true));
  const Vector3d zero(0, 0, 0);
  EXPECT_FALSE(m.insert(3, 0, at(0, 0, 0), &zero, true));
  EXPECT_EQ(m.rejected(), 2u);
}

TEST(Deviation, MisnumberedRingsAreMatchedToTheNearestConnector) {
  ConnectorModel m;
  for (int i = 0; i <= 10; ++i)
    for (int c = 0; c < 3; ++c)
      m.insert(c, i * 10 * MS, at(0, 0, 50.0 * c), nullptr, true);
  sf::tf::LookupParams lp;
  /* The detector numbered the rings 0 and 1 but they are connectors 1 and 2 (base out of view),
   * each 1 mm off: the deviations are 1 mm, not 50. */
  std::vector<DetectedConnector> det(2);
  det[0].index = 0;
  det[0].center = Vector3d(1, 0, 50);
  det[1].index = 1;
  det[1].center = Vector3d(0, 1, 100);
  Evaluation e = evaluateDeviation(det, m, 50 * MS, lp);
  ASSERT_TRUE(e.known);
  ASSERT_EQ(e.connectors.size(), 2u);
  EXPECT_NEAR(e.worst_mm, 1.0, 1e-9);
  ASSERT_EQ(e.reidentified.size(), 2u);
  EXPECT_NE(e.reason.find("ring 1 matched to connector 2"), std::string::npos) << e.reason;
  /* A real deviation below half the spacing is measured against the ring's own connector. */
  det[0].index = 1;
  det[0].center = Vector3d(12, 0, 50);
  det[1].index = 2;
  det[1].center = Vector3d(0, 0, 100);
  e = evaluateDeviation(det, m, 50 * MS, lp);
  EXPECT_NEAR(e.worst_mm, 12.0, 1e-9);
  EXPECT_EQ(e.worst_index, 1);
  EXPECT_TRUE(e.reidentified.empty());
  /* A ring near no connector keeps its index: the large deviation is reported, never hidden. */
  det.resize(1);
  det[0].index = 2;
  det[0].center = Vector3d(40, 0, 100);
  e = evaluateDeviation(det, m, 50 * MS, lp);
  EXPECT_NEAR(e.worst_mm, 40.0, 1e-9);
  EXPECT_EQ(e.worst_index, 2);
  /* An unnumbered ring is matched to the connector it is near, and ignored when near none. */
  det.resize(2);
  det[0].index = -1;
  det[0].center = Vector3d(3, 0, 100);
  det[1].index = -1;
  det[1].center = Vector3d(0, 40, 0);
  e = evaluateDeviation(det, m, 50 * MS, lp);
  ASSERT_TRUE(e.known);
  ASSERT_EQ(e.connectors.size(), 1u);
  EXPECT_EQ(e.connectors[0].index, 2);
  EXPECT_NEAR(e.connectors[0].deviation_mm, 3.0, 1e-9);
  EXPECT_NE(e.reason.find("unnumbered ring matched to connector 2"), std::string::npos) << e.reason;
  det.resize(1);
  det[0].center = Vector3d(0, 40, 0);
  e = evaluateDeviation(det, m, 50 * MS, lp);
  EXPECT_FALSE(e.known);
  /* Two rings may not share a connector: the one with the right index keeps it. */
  det.resize(2);
  det[0].index = 1;
  det[0].center = Vector3d(0, 0, 51);
  det[1].index = 2;
  det[1].center = Vector3d(0, 0, 55); /* misnumbered, near connector 1 which is taken */
  e = evaluateDeviation(det, m, 50 * MS, lp);
  ASSERT_EQ(e.connectors.size(), 2u);
  EXPECT_EQ(e.connectors[0].index, 1);
  EXPECT_NEAR(e.connectors[0].deviation_mm, 1.0, 1e-9);
  EXPECT_EQ(e.connectors[1].index, 2);
  EXPECT_NEAR(e.connectors[1].deviation_mm, 45.0, 1e-9);
}

TEST(Backbone, SplineThroughPointsAndAgreement) {
  /* points on a circle arc of radius 100 mm (a constant-curvature module) */
  std::vector<Vector3d> pts;
  for (int i = 0; i < 4; ++i) {
    const double a = i * 0.25;
    pts.emplace_back(100 * (1 - std::cos(a)), 0, 100 * std::sin(a));
  }
  std::vector<Vector3d> bb;
  sampleBackbone(pts, 16, &bb);
  ASSERT_EQ(bb.size(), 3u * 16 + 1);
  for (size_t i = 0; i < pts.size(); ++i)
    EXPECT_LT((bb[i * 16] - pts[i]).norm(), 1e-9);
  /* the spline stays close to the true arc */
  double worst = 0;
  for (const auto &p : bb) {
    const double r = std::hypot(p.x() - 100, p.z());
    worst = std::max(worst, std::abs(r - 100));
  }
  std::printf("backbone spline through 4 centres 25 mm apart on a 100 mm radius arc: max "
              "distance from the arc %.4f mm\n",
              worst);
  EXPECT_LT(worst, 0.2);
  /* a centre line on the arc agrees within the spline error; one shifted by 2 mm does not */
  std::vector<Vector3d> cl, shifted;
  for (int i = 1; i < 30; ++i) {
    const double a = 0.75 * i / 30.0;
    cl.emplace_back(100 * (1 - std::cos(a)), 0, 100 * std::sin(a));
    shifted.emplace_back(100 * (1 - std::cos(a)), 2, 100 * std::sin(a));
  }
  double rms, mx;
  EXPECT_EQ(centerlineAgreement(cl, bb, &rms, &mx), 29);
  std::printf("centre line on the arc: agreement rms %.4f mm, max %.4f mm\n", rms, mx);
  EXPECT_LT(mx, 0.2);
  centerlineAgreement(shifted, bb, &rms, &mx);
  EXPECT_NEAR(rms, 2.0, 0.2);
  /* degenerate inputs */
  sampleBackbone({pts[0]}, 8, &bb);
  EXPECT_TRUE(bb.empty());
  EXPECT_EQ(centerlineAgreement(cl, bb, &rms, &mx), 0);
  EXPECT_DOUBLE_EQ(rms, -1.0);
  sampleBackbone({pts[0], pts[0]}, 8, &bb); /* coincident points: no NaN */
  for (const auto &p : bb)
    EXPECT_TRUE(p.allFinite());
}
