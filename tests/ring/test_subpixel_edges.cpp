#include <gtest/gtest.h>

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
