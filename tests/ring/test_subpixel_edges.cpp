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
// (Gaussian sigma 0.8 px): the crossing is found within 0.07 px of the true edge. What is left
// is the phase-dependent bias of bilinear sampling (it averages out along an ellipse); the
// local +-2 px mid-level costs ~0.01 px here against min/max levels but removes the pull of
// highlights inside the band on real scenes.
TEST(SubpixelEdges, SyntheticStepAndNoContrast) {
  double worst = 0;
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
    ASSERT_TRUE(refineEdgePoint(Gb, {9.0, 10.5}, {1, 0}, EdgeSearchParams(), out));
    worst = std::max(worst, std::abs(out.x - edge));
  }
  std::printf("worst step error %.4f px\n", worst);
  EXPECT_LT(worst, 0.07);
  cv::Point2d out;
  cv::Mat flat(20, 20, CV_32F, cv::Scalar(50));
  EXPECT_FALSE(refineEdgePoint(flat, {9.0, 10.5}, {1, 0}, EdgeSearchParams(), out));
}
