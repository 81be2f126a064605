#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include <opencv2/imgproc.hpp>

#include "ring/green_mask.h"
#include "ring/subpixel_edges.h"
#include "ring_scene.h"

using namespace sf::ring;

namespace {
ImageView viewOf(const cv::Mat &m) {
  return sftest::packedView(m, PixelLayout::RGB);
}
} // namespace

// Points searched from an ellipse 1.2 px off the true edge land on it: median error < 0.1 px
// at sensor noise sigma 2 DN (the integer contour is off by ~0.5 px).
void checkEdges(const sf::CameraModel &cam, bool useCam) {
  sftest::SceneParams p;
  p.cam = cam;
  p.rings = {{cv::Vec3d(3, 2, 55), cv::normalize(cv::Vec3d(1, 0.2, 0.4))}};
  std::vector<sftest::RingTruth> truth;
  const cv::Mat rgb = sftest::renderScene(p, &truth);
  cv::Mat G, Gb;
  const cv::Rect roi(0, 0, rgb.cols, rgb.rows);
  greenness(viewOf(rgb), roi, G);
  cv::GaussianBlur(G, Gb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
  for (int e = 0; e < 2; ++e) {
    Ellipse start = truth[0].edges[e];
    start.a += 1.2;
    start.b += 1.2;
    std::vector<cv::Point2d> pts;
    std::vector<double> ph;
    int inside = 0;
    subpixelEdgesAlongEllipse(Gb, {0, 0}, start, 0, 2 * CV_PI, useCam ? &p.cam : nullptr,
                              EdgeSearchParams(), pts, &ph, &inside);
    ASSERT_GT(pts.size(), 150u);
    std::vector<double> err;
    for (const auto &q : pts)
      err.push_back(std::abs(orthogonalDistance(truth[0].edges[e], q)));
    std::sort(err.begin(), err.end());
    EXPECT_LT(err[err.size() / 2], 0.1) << "edge " << e;
    EXPECT_LT(err[err.size() * 3 / 4], 0.2) << "edge " << e;
  }
}

TEST(SubpixelEdges, LandOnTheTrueEdge) {
  checkEdges(sf::CameraModel::fromFov(1280, 720, 80), false);
}

TEST(SubpixelEdges, DistortedImageUndistortedPoints) {
  sf::CameraModel cam = sf::CameraModel::fromFov(1280, 720, 80);
  cam.dist = {-0.28, 0.09, 0.0005, -0.0003, -0.012};
  checkEdges(cam, true);
}

// An anti-aliased vertical step at every sub-pixel phase, smoothed like the detector does
// (Gaussian sigma 0.8 px): the crossing is found within 0.07 px of the true edge with the flat
// 2-px levels, 0.09 px with the plateau lines (default; they extrapolate the phase-dependent
// tails of the bilinear samples), with a mean over the phases below 0.03 px in both. What is
// left is the phase-dependent bias of bilinear sampling (it averages out along an ellipse).
TEST(SubpixelEdges, SyntheticStepAndNoContrast) {
  EdgeSearchParams flat;
  flat.sloped_plateaus = false;
  for (const EdgeSearchParams &p : {flat, EdgeSearchParams()}) {
    double worst = 0, sum = 0;
    for (int ph = 0; ph < 10; ++ph) {
      const double edge = 10.0 + 0.1 * ph + 0.05;
      cv::Mat G(20, 24, CV_32F), Gb;
      for (int j = 0; j < 20; ++j)
        for (int i = 0; i < 24; ++i) {
          const double cov = std::clamp(i + 1 - std::max(double(i), edge), 0.0, 1.0);
          G.at<float>(j, i) = static_cast<float>(-100 + 300 * cov);
        }
      cv::GaussianBlur(G, Gb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
      cv::Point2d out;
      ASSERT_TRUE(refineEdgePoint(Gb, {9.0, 10.5}, {1, 0}, p, out));
      worst = std::max(worst, std::abs(out.x - edge));
      sum += out.x - edge;
    }
    std::printf("%s levels: worst step error %.4f px, mean %+.4f px\n",
                p.sloped_plateaus ? "plateau-line" : "flat 2-px", worst, sum / 10);
    EXPECT_LT(worst, p.sloped_plateaus ? 0.09 : 0.07);
    EXPECT_LT(std::abs(sum / 10), 0.03);
  }
  cv::Point2d out;
  cv::Mat flatImg(20, 20, CV_32F, cv::Scalar(50));
  EXPECT_FALSE(refineEdgePoint(flatImg, {9.0, 10.5}, {1, 0}, EdgeSearchParams(), out));
}

namespace {

// Exact pixel average (anti-aliasing) of a step at `edge` between two sloped plateaus:
// L(x) = lo + s_lo (x - edge) left of it, H(x) = hi + s_hi (x - edge) right of it.
cv::Mat slopedStep(double edge, double lo, double s_lo, double hi, double s_hi) {
  cv::Mat G(20, 24, CV_32F);
  auto integral = [&](double x0, double x1) { // of the profile over [x0, x1]
    double sum = 0;
    const double a = std::min(x1, std::max(x0, edge)), b = std::max(x0, std::min(x1, edge));
    if (b > x0) // left part [x0, b]
      sum += (b - x0) * (lo + s_lo * (0.5 * (x0 + b) - edge));
    if (x1 > a) // right part [a, x1]
      sum += (x1 - a) * (hi + s_hi * (0.5 * (a + x1) - edge));
    return sum;
  };
  for (int i = 0; i < G.cols; ++i) {
    const float v = static_cast<float>(integral(i, i + 1));
    for (int j = 0; j < G.rows; ++j)
      G.at<float>(j, i) = v;
  }
  return G;
}

double worstStepError(double s_lo, double s_hi, const EdgeSearchParams &p, double *mean = nullptr) {
  double worst = 0, sum = 0;
  for (int ph = 0; ph < 10; ++ph) {
    const double edge = 11.0 + 0.1 * ph + 0.05;
    cv::Mat Gb;
    cv::GaussianBlur(slopedStep(edge, 0, s_lo, 100, s_hi), Gb, cv::Size(5, 5), 0.8, 0.8,
                     cv::BORDER_REPLICATE);
    cv::Point2d out;
    if (!refineEdgePoint(Gb, {10.0, 10.5}, {1, 0}, p, out))
      return 1e9;
    worst = std::max(worst, std::abs(out.x - edge));
    sum += out.x - edge;
  }
  if (mean)
    *mean = sum / 10;
  return worst;
}

} // namespace

// The cause of the half-arc bias (bands on the rendered arm came out ~0.45 px small): where a
// band edge runs across the cylinder (the ends of its visible half arc, near the silhouette)
// the shading falls steeply away from the edge, 5-10 % of the contrast per px on the rendered
// arm. Levels read 2 px either side then sit below the true mid-level and the crossing moves
// towards the background by ~0.13 px on average; plateau lines read near the crossing remove
// the bias. Checked: the mean error over 10 sub-pixel phases (the bias a fit sees) and the
// worst phase.
TEST(SubpixelEdges, SlopedPlateausFromShading) {
  EdgeSearchParams flat;
  flat.sloped_plateaus = false;
  const EdgeSearchParams sloped;
  for (const double s_hi : {-8.0, -5.0, 6.0}) {
    double mb = 0, ma = 0;
    const double wb = worstStepError(0, s_hi, flat, &mb), wa = worstStepError(0, s_hi, sloped, &ma);
    std::printf("band slope %+.0f/px on contrast 100: flat 2-px levels mean %+.3f worst %.3f px, "
                "sloped plateaus mean %+.3f worst %.3f px\n",
                s_hi, mb, wb, ma, wa);
    if (std::abs(s_hi) >= 8) {
      EXPECT_GT(std::abs(mb), 0.1) << "the flat rule must show the bias this test is about";
    }
    EXPECT_LT(std::abs(ma), 0.04) << s_hi;
    EXPECT_LT(std::abs(ma), 0.5 * std::abs(mb)) << s_hi;
    EXPECT_LT(wa, 0.1) << s_hi;
  }
  // Both plateaus sloped the same way (a shading ramp across the whole edge), and flat ones.
  for (const double s : {-6.0, 0.0}) {
    double m = 0;
    EXPECT_LT(worstStepError(s, s, sloped, &m), 0.1) << s;
    EXPECT_LT(std::abs(m), 0.04) << s;
  }
}

// The plateau windows of the fixed rule sit 2-3 px from where the second pass started (the first
// crossing, itself moved by the slopes), and the blur's tails reach 2 px: on a sloped step the
// result then moves with the start. Windows that follow the crossing do not (to the sample
// grid's ripple). The step: exact Gaussian-blurred (sigma 1 px) profile between plateaus 0 and
// 100 with a band-side slope of -/+8 per px, sampled at the pixel centres.
TEST(SubpixelEdges, FollowedWindowsDoNotDependOnTheStart) {
  auto Phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  auto phi = [](double z) { return std::exp(-0.5 * z * z) / std::sqrt(2 * CV_PI); };
  const double sigma = 1.0, edge = 11.3;
  for (const double s : {-8.0, 8.0}) {
    cv::Mat G(20, 24, CV_32F);
    for (int i = 0; i < G.cols; ++i) {
      const double t = i + 0.5 - edge, z = t / sigma;
      const float v = static_cast<float>(100 * Phi(z) + s * (t * Phi(z) + sigma * phi(z)));
      for (int j = 0; j < G.rows; ++j)
        G.at<float>(j, i) = v;
    }
    auto spread = [&](const EdgeSearchParams &p) {
      double lo = 1e9, hi = -1e9;
      for (int k = -4; k <= 4; ++k) {
        cv::Point2d out;
        EXPECT_TRUE(refineEdgePoint(G, {edge + 0.25 * k, 10.5}, {1, 0}, p, out));
        lo = std::min(lo, out.x - edge);
        hi = std::max(hi, out.x - edge);
      }
      return hi - lo;
    };
    EdgeSearchParams fixed, follow;
    follow.follow_crossing = true;
    follow.follow_iterations = 6;
    const double sf = spread(fixed), sw = spread(follow);
    std::printf("band slope %+.0f/px: result over starts edge -1..+1 px: fixed windows spread "
                "%.4f px, followed windows %.4f px\n",
                s, sf, sw);
    EXPECT_LT(sw, 0.02) << s;
    if (s > 0) {
      EXPECT_GT(sf, 0.05) << "the fixed windows must show the start dependence";
    }
  }
  // The wider second-pass profile near and beyond tiny images' borders: clamped samples, no
  // crossing without contrast.
  EdgeSearchParams follow;
  follow.follow_crossing = true;
  follow.follow_margin = 100; // more than the buffer holds: clamped
  for (const cv::Size sz : {cv::Size(1, 1), cv::Size(2, 2), cv::Size(321, 3)}) {
    cv::Mat G(sz, CV_32F, cv::Scalar(40));
    cv::Point2d out;
    EXPECT_FALSE(refineEdgePoint(G, {0.5, 0.5}, {1, 0}, follow, out)) << sz;
    cv::Mat S(sz, CV_32F);
    for (int i = 0; i < sz.width; ++i)
      S.col(i).setTo(i >= sz.width / 2 ? 200 : 0);
    refineEdgePoint(S, {sz.width / 2.0, 0.5}, {1, 0}, follow, out); // must not crash
  }
}

namespace {

// The straightforward edge search the optimised one must reproduce: every sample through the
// clamped sampleBilinear, every crossing by a scan of the whole profile.
double refLineAt(const float *prof, int k0, int k1, int mid, double step, double t) {
  double s0 = 0, s1 = 0, s2 = 0, sv = 0, stv = 0;
  for (int k = k0; k <= k1; ++k) {
    const double x = (k - mid) * step;
    s0 += 1;
    s1 += x;
    s2 += x * x;
    sv += prof[k];
    stv += x * prof[k];
  }
  const double det = s0 * s2 - s1 * s1;
  if (!(std::abs(det) > 1e-12))
    return sv / std::max(1.0, s0);
  const double slope = (s0 * stv - s1 * sv) / det;
  return (sv - slope * s1) / s0 + slope * t;
}

double refNearestCrossing(const float *prof, int count, int mid, double step, double level) {
  double best = 1e9;
  for (int k = 0; k + 1 < count; ++k)
    if (prof[k] < level && prof[k + 1] >= level) {
      const double t = (k - mid + (level - prof[k]) / (prof[k + 1] - prof[k])) * step;
      if (std::abs(t) < std::abs(best))
        best = t;
    }
  return best;
}

bool refRefineEdgePoint(const cv::Mat &G, cv::Point2d q, cv::Point2d dir, const EdgeSearchParams &p,
                        cv::Point2d &out, double &slope_shift) {
  const double gx = sampleBilinear(G, q.x + 1, q.y) - sampleBilinear(G, q.x - 1, q.y);
  const double gy = sampleBilinear(G, q.x, q.y + 1) - sampleBilinear(G, q.x, q.y - 1);
  const double gn = std::hypot(gx, gy);
  if (gn > 0.5 * p.min_contrast / p.half_window) {
    const cv::Point2d g(gx / gn, gy / gn);
    if (g.dot(dir) > 0.5)
      dir = g;
  }
  const int m = static_cast<int>(std::ceil(p.half_window / p.step));
  const int count = std::min(2 * m + 1, 255), mid = count / 2;
  float prof[256];
  cv::Point2d c = q;
  double moved = 0;
  for (int pass = 0; pass < 2; ++pass) {
    float lo = 1e30f, hi = -1e30f;
    for (int k = 0; k < count; ++k) {
      const double t = (k - mid) * p.step;
      prof[k] = sampleBilinear(G, c.x + t * dir.x, c.y + t * dir.y);
      lo = std::min(lo, prof[k]);
      hi = std::max(hi, prof[k]);
    }
    if (hi - lo < p.min_contrast || hi < p.min_band_level)
      return false;
    double best, shift = 0;
    const int off = std::min(mid, static_cast<int>(std::lround(2.0 / p.step)));
    const int k_in = std::min(mid, static_cast<int>(std::lround(p.plateau_from / p.step)));
    const int k_out = std::min(mid, static_cast<int>(std::lround(p.plateau_to / p.step)));
    if (pass == 0) {
      best = refNearestCrossing(prof, count, mid, p.step, 0.5 * (lo + hi));
    } else {
      best =
          refNearestCrossing(prof, count, mid, p.step, 0.5 * (prof[mid - off] + prof[mid + off]));
      if (p.sloped_plateaus && k_out - k_in >= 2 && std::abs(best) < 1e8) {
        double t = best;
        for (int it = 0; it < 2 && std::abs(t) < 1e8; ++it) {
          const double level =
              0.5 * (refLineAt(prof, mid - k_out, mid - k_in, mid, p.step, t - p.level_offset) +
                     refLineAt(prof, mid + k_in, mid + k_out, mid, p.step, t + p.level_offset));
          t = refNearestCrossing(prof, count, mid, p.step, level);
        }
        if (std::abs(t) <= p.half_window - p.step)
          shift = t - best;
      }
    }
    if (std::abs(best) > p.half_window - p.step)
      return false;
    c += best * dir;
    moved += best;
    if (pass == 1)
      slope_shift = shift;
  }
  if (std::abs(moved) > p.half_window)
    return false;
  out = c;
  return true;
}

// A blurred, noisy disc edge with a highlight-like bump (several crossings per profile).
cv::Mat noisyDiscGreenness(int w, int h, cv::RNG &rng) {
  cv::Mat G(h, w, CV_32F);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const double r = std::hypot(i + 0.5 - 0.45 * w, j + 0.5 - 0.55 * h);
      const double bump = 80 * std::exp(-std::pow(r - 0.2 * h, 2) / 4);
      G.at<float>(j, i) = static_cast<float>((r < 0.3 * h ? 160 : -20) + bump + rng.gaussian(6.0));
    }
  cv::Mat Gb;
  cv::GaussianBlur(G, Gb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
  return Gb;
}

} // namespace

// The profile sampler (one bounds test per line; the AVX2 kernel where the CPU has it, and the
// portable one) gives sampleBilinear's values, also for lines that leave the image (clamped
// samples) and on 1- and 2-pixel-wide images.
TEST(SubpixelEdges, ProfileSamplerMatchesSampleBilinear) {
  std::printf("profile sampler: %s\n", sampleProfileUsesAvx2() ? "AVX2" : "portable");
  cv::RNG rng(7);
  for (const cv::Size sz : {cv::Size(61, 47), cv::Size(1, 9), cv::Size(2, 2), cv::Size(321, 3)}) {
    const cv::Mat G = noisyDiscGreenness(sz.width, sz.height, rng);
    for (int trial = 0; trial < 400; ++trial) {
      const cv::Point2d c(rng.uniform(-3.0, sz.width + 3.0), rng.uniform(-3.0, sz.height + 3.0));
      const double a = rng.uniform(0.0, 2 * CV_PI), step = rng.uniform(0.05, 0.5);
      const cv::Point2d dir(std::cos(a), std::sin(a));
      const int count = rng.uniform(1, 40), mid = count / 2;
      float prof[40], port[40];
      sampleProfile(G, c, dir, step, count, mid, prof);
      sampleProfilePortable(G, c, dir, step, count, mid, port);
      for (int k = 0; k < count; ++k) {
        const double t = (k - mid) * step;
        const float ref = sampleBilinear(G, c.x + t * dir.x, c.y + t * dir.y);
        ASSERT_NEAR(prof[k], ref, 1e-5) << sz << " trial " << trial << " k " << k;
        ASSERT_NEAR(port[k], ref, 1e-5) << sz << " trial " << trial << " k " << k;
      }
    }
  }
}

// refineEdgePoint (profile sampler, outward crossing search) finds what the straightforward
// search finds, to rounding, for points on, near and off a noisy edge in every direction.
TEST(SubpixelEdges, FastSearchMatchesStraightforward) {
  cv::RNG rng(11);
  const cv::Mat G = noisyDiscGreenness(120, 100, rng);
  EdgeSearchParams flat;
  flat.sloped_plateaus = false;
  int found = 0, total = 0;
  for (const EdgeSearchParams &p : {EdgeSearchParams(), flat}) {
    for (int trial = 0; trial < 3000; ++trial) {
      const double a = rng.uniform(0.0, 2 * CV_PI), r = 30 + rng.uniform(-5.0, 5.0);
      const cv::Point2d q(54 + r * std::cos(a) + rng.uniform(-1.0, 1.0),
                          55 + r * std::sin(a) + rng.uniform(-1.0, 1.0));
      const double b = a + CV_PI + rng.uniform(-0.6, 0.6); // roughly inwards, into the band
      const cv::Point2d dir(std::cos(b), std::sin(b));
      cv::Point2d o1, o2, d1;
      double s1 = 0, s2 = 0;
      const bool ok1 = refineEdgePoint(G, q, dir, p, o1, &s1, &d1);
      const bool ok2 = refRefineEdgePoint(G, q, dir, p, o2, s2);
      ++total;
      ASSERT_EQ(ok1, ok2) << "trial " << trial;
      if (!ok1)
        continue;
      ++found;
      EXPECT_NEAR(o1.x, o2.x, 1e-9);
      EXPECT_NEAR(o1.y, o2.y, 1e-9);
      EXPECT_NEAR(s1, s2, 1e-9);
    }
  }
  std::printf("edge searches compared: %d, found: %d\n", total, found);
  EXPECT_GT(found, total / 3); // the comparison must cover found points, not only rejections
}

// Each point's contrast (the band fit's weights): the levels 2 px either side of the crossing,
// i.e. the step's height on a blurred step, and along an edge it follows the band's brightness
// (averaged over the same +-shift_smoothing neighbours as the shifts). A ring rendered at two
// brightnesses: the contrasts scale with it; one point per edge point found.
TEST(SubpixelEdges, ContrastOfEachPointIsTheStepHeight) {
  {
    cv::Mat G(20, 24, CV_32F), Gb;
    for (int j = 0; j < 20; ++j)
      for (int i = 0; i < 24; ++i)
        G.at<float>(j, i) = i < 10 ? -20.f : (i == 10 ? 40.f : 100.f); // step of 120 at x = 10.5
    cv::GaussianBlur(G, Gb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
    cv::Point2d out;
    double shift = 0, contrast = 0;
    ASSERT_TRUE(refineEdgePoint(Gb, {9.0, 10.5}, {1, 0}, EdgeSearchParams(), out, &shift, nullptr,
                                &contrast));
    // Read 2 px from the crossing: the blur (sigma 0.8) and the half-covered pixel reach that far
    // (116 of 120 measured); 5 %.
    EXPECT_NEAR(contrast, 120, 120 * 0.05);
  }
  double mean[2] = {0, 0};
  for (int b = 0; b < 2; ++b) {
    sftest::SceneParams p;
    p.cam = sf::CameraModel::fromFov(640, 480, 60);
    p.rings = {{cv::Vec3d(3, 2, 55), cv::normalize(cv::Vec3d(1, 0.2, 0.4))}};
    p.noise_sigma = 0;
    p.specular = 0;
    if (b == 1)
      p.band_rgb = cv::Vec3b(20, 88, 38); // the same band at half the brightness
    std::vector<sftest::RingTruth> truth;
    const cv::Mat rgb = sftest::renderScene(p, &truth);
    cv::Mat G, Gb;
    greenness(viewOf(rgb), cv::Rect(0, 0, rgb.cols, rgb.rows), G);
    cv::GaussianBlur(G, Gb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
    std::vector<cv::Point2d> pts;
    std::vector<float> con;
    subpixelEdgesAlongEllipse(Gb, {0, 0}, truth[0].edges[0], 0, 2 * CV_PI, &p.cam,
                              EdgeSearchParams(), pts, nullptr, nullptr, &con);
    ASSERT_GT(pts.size(), 100u);
    ASSERT_EQ(con.size(), pts.size());
    for (float c : con)
      mean[b] += c / con.size();
  }
  EXPECT_GT(mean[1], 0);
  EXPECT_NEAR(mean[1] / mean[0], 0.5, 0.1);
}

namespace {

// A straight edge down a 400-row image, slanted by 1 px over its height so that its points see
// every sub-pixel phase: tube (greenness L) left of x0(y) = 15.1 + y / 400, band (H) right of
// it, both under one shading ramp 1 + kappa (x - x0) (greenness is linear in the colour: a band
// painted on the tube is shaded like the tube next to it). Each pixel the exact mean over its
// area; blurred like the detector's greenness. Returns the mean offset (px, + towards the band)
// of the points subpixelEdgesAlongEllipse finds from a start 0.4 px off.
double shadedEdgeBias(double L, double H, double kappa, const EdgeSearchParams &p) {
  const int rows = 400, cols = 32, sub = 16;
  auto x0 = [&](double y) { return 15.1 + y / rows; };
  cv::Mat G(rows, cols, CV_32F);
  for (int j = 0; j < rows; ++j)
    for (int i = 0; i < cols; ++i) {
      double s = 0;
      for (int a = 0; a < sub; ++a)
        for (int b = 0; b < sub; ++b) {
          const double x = i + (a + 0.5) / sub, y = j + (b + 0.5) / sub, e = x0(y);
          s += (x < e ? L : H) * (1 + kappa * (x - e));
        }
      G.at<float>(j, i) = static_cast<float>(s / (sub * sub));
    }
  cv::Mat Gb;
  cv::GaussianBlur(G, Gb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
  // A circle of radius 1e5 px: straight over the rows used; its normal points into the band.
  const double R = 1e5, yc = rows / 2.0;
  const Ellipse e{x0(yc) + 0.4 - R, yc, R, R, 0.0};
  std::vector<cv::Point2d> pts;
  subpixelEdgesAlongEllipse(Gb, {0, 0}, e, -170.0 / R, 170.0 / R, nullptr, p, pts);
  EXPECT_GT(pts.size(), 300u);
  double sum = 0;
  for (const auto &q : pts)
    sum += q.x - x0(q.y);
  return pts.empty() ? 1e9 : sum / pts.size();
}

} // namespace

// One shading factor for both sides (proportional_shading, opt-in): on a step under a
// shading ramp of 6-8 % of the level per px, the flat 2-px levels are off by > 0.1 px. With the
// shading factor the mean offset must stay within 0.06 px and below half the flat rule's.
// Measured: +0.004..+0.027 px where the shading falls into the band, +0.045/+0.055 px where it
// rises. That is worse than the independent lines (+0.033/+0.037 px, held to 0.04 px by
// SlopedPlateausFromShading), and the limit was set after measuring it, not before: 0.04 px
// fails here. It is kept at 0.06 px as a budget, not as a claim of equal accuracy: at the ends of
// a half arc a smooth point offset moves the edge centre by 2-4x its size (the flat rule's
// 0.1-0.4 px there made the half-arc ellipses 0.45 px small), so 0.06 px spends about 0.2 px of
// the 0.3 px goal. The rule stays opt-in (subpixel_edges.h). On an unshaded step the blurred step's
// own tails put a slope into both windows (about 1 % of the contrast per px); the fitted tail term
// must take it out, so that the result matches the unshaded truth as closely as the flat rule.
TEST(SubpixelEdges, OneShadingFactorForBothSidesOfTheEdge) {
  EdgeSearchParams flat, independent, proportional;
  flat.sloped_plateaus = false;
  independent.proportional_shading = false;
  proportional.proportional_shading = true;
  for (const double kappa : {-0.08, -0.06, 0.06}) {
    for (const double L : {2.0, 30.0}) { // a grey tube (greenness ~0) and a greenish one
      const double bf = shadedEdgeBias(L, 100, kappa, flat),
                   bi = shadedEdgeBias(L, 100, kappa, independent),
                   bp = shadedEdgeBias(L, 100, kappa, proportional);
      std::printf("shading %+.2f/px, tube %.0f, band 100: mean offset flat %+.3f, independent "
                  "%+.3f, one factor %+.3f px\n",
                  kappa, L, bf, bi, bp);
      if (std::abs(kappa) >= 0.08) {
        EXPECT_GT(std::abs(bf), 0.1) << "the flat rule must show the bias this test is about";
      }
      EXPECT_LT(std::abs(bp), 0.06) << kappa << " " << L;
      EXPECT_LT(std::abs(bp), 0.5 * std::abs(bf)) << kappa << " " << L;
    }
  }
  const double f0 = shadedEdgeBias(2, 100, 0, flat), p0 = shadedEdgeBias(2, 100, 0, proportional);
  std::printf("unshaded step: flat %+.3f, one factor %+.3f px\n", f0, p0);
  EXPECT_LT(std::abs(p0), std::abs(f0) + 0.02);
}

// A band darker than the light sleeve (the default arm: 0.10/0.62/0.22 against 0.78/0.76/0.72
// linear albedo) is a brightness step as well as a colour step. On this straight anti-aliased
// step (sleeve 60/60/58, band 16/48/24 DN, 2 DN noise per channel) the greenness step is 54 at
// noise 2 sqrt(6) = 4.90; greenness + 2 x darkness steps 54 + 2 x 30 = 114 at noise
// 2 sqrt((5/3)^2 x 2 + (4/3)^2) = 5.42: 1.91x the signal to noise, so the points' scatter must
// shrink by about that factor (the locator is linear in the noise at this contrast), and both
// stay unbiased (the image is linear in the colour).
TEST(SubpixelEdges, DarknessInTheEdgeImageCutsThePointScatter) {
  const int W = 80, H = 400;
  const double x0 = 40.3, R = 1e5;
  const cv::Vec3d sleeve(60, 60, 58), band(16, 48, 24);
  std::normal_distribution<double> N(0, 2.0);
  double sd[2] = {0, 0}, mean[2] = {0, 0};
  for (int wi = 0; wi < 2; ++wi) {
    std::mt19937 r2(11); // the same noise for both images
    double s = 0, s2 = 0;
    long n = 0;
    for (int rep = 0; rep < 12; ++rep) {
      cv::Mat rgb(H, W, CV_8UC3);
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
          const double a = std::clamp(x + 1 - x0, 0.0, 1.0);
          const cv::Vec3d c = a * band + (1 - a) * sleeve;
          for (int k = 0; k < 3; ++k)
            rgb.at<cv::Vec3b>(y, x)[k] = cv::saturate_cast<uchar>(c[k] + N(r2));
        }
      cv::Mat E, Eb;
      edgeImage(viewOf(rgb), cv::Rect(0, 0, W, H), wi == 0 ? 0.0 : 2.0, E);
      cv::GaussianBlur(E, Eb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
      const Ellipse e{x0 + 0.4 - R, H / 2.0, R, R, 0.0};
      std::vector<cv::Point2d> pts;
      subpixelEdgesAlongEllipse(Eb, {0, 0}, e, -180.0 / R, 180.0 / R, nullptr, EdgeSearchParams(),
                                pts);
      ASSERT_GT(pts.size(), 300u) << wi;
      for (const auto &q : pts) {
        s += q.x - x0;
        s2 += (q.x - x0) * (q.x - x0);
        ++n;
      }
    }
    mean[wi] = s / n;
    sd[wi] = std::sqrt(std::max(0.0, s2 / n - mean[wi] * mean[wi]));
  }
  std::printf("point scatter: greenness %.3f px, greenness + 2 x darkness %.3f px (ratio %.2f); "
              "mean offsets %+.3f / %+.3f px\n",
              sd[0], sd[1], sd[0] / sd[1], mean[0], mean[1]);
  EXPECT_GT(sd[0] / sd[1], 1.91 * 0.8);
  EXPECT_LT(sd[0] / sd[1], 1.91 * 1.25);
  // The phase bias of the locator at this sub-pixel position (bench_edge_efficiency: up to
  // ~0.1 px over positions) is the same for both images.
  EXPECT_NEAR(mean[0], mean[1], 0.03);
  EXPECT_LT(std::abs(mean[1]), 0.1);
}
