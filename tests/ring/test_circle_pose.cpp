#include <gtest/gtest.h>

#include <random>

#include "ring/circle_pose.h"

using namespace sf::ring;

TEST(CirclePose, RoundTripGivesTheTruthAsOneOfTwo) {
  sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 80);
  cam.fy *= 1.01; // non-square pixels are handled
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> U(-1, 1), Z(40, 80);
  int n = 0;
  for (int t = 0; t < 500; ++t) {
    const cv::Vec3d c(25 * U(rng), 15 * U(rng), Z(rng));
    cv::Vec3d nrm = cv::normalize(cv::Vec3d(U(rng), U(rng), U(rng)));
    if (axisAngleDeg(nrm, cv::normalize(c)) > 85)
      continue; // nearly edge-on: no ellipse
    Ellipse e;
    ASSERT_TRUE(projectCircle(cam, c, nrm, 7.5, e));
    CirclePose s[2];
    ASSERT_EQ(circlePosesFromEllipse(e, cam, 7.5, s), 2);
    int match = -1;
    for (int k = 0; k < 2; ++k)
      if (cv::norm(s[k].center - c) < 1e-6 && axisAngleDeg(s[k].normal, nrm) < 1e-5)
        match = k;
    ASSERT_GE(match, 0) << "trial " << t;
    // Both solutions reproject onto the same ellipse.
    for (int k = 0; k < 2; ++k) {
      Ellipse f;
      ASSERT_TRUE(projectCircle(cam, s[k].center, s[k].normal, 7.5, f));
      EXPECT_NEAR(f.cx, e.cx, 1e-6);
      EXPECT_NEAR(f.a, e.a, 1e-6);
      EXPECT_GT(s[k].normal.dot(s[k].center), 0); // sign convention: away from the camera
    }
    ++n;
  }
  EXPECT_GT(n, 400);
}

// The ellipse centre is not the image of the circle centre; the pose gives the true one.
TEST(CirclePose, PerspectiveBiasIsRemoved) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(1920, 1080, 80);
  const cv::Vec3d c(10, 5, 40);
  const cv::Vec3d n = cv::normalize(cv::Vec3d(0.2, 0.8, 0.5));
  Ellipse e;
  ASSERT_TRUE(projectCircle(cam, c, n, 7.5, e));
  const cv::Point2d truth = projectUndistorted(cam, c);
  EXPECT_GT(cv::norm(truth - cv::Point2d(e.cx, e.cy)), 3.0); // the bias is real (> 3 px here)
  CirclePose s[2];
  ASSERT_EQ(circlePosesFromEllipse(e, cam, 7.5, s), 2);
  const double err = std::min(cv::norm(projectUndistorted(cam, s[0].center) - truth),
                              cv::norm(projectUndistorted(cam, s[1].center) - truth));
  EXPECT_LT(err, 1e-6);
}

TEST(CirclePose, BadInput) {
  const sf::CameraModel cam = sf::CameraModel::fromFov(640, 480, 60);
  CirclePose s[2];
  Ellipse bad;
  EXPECT_EQ(circlePosesFromEllipse(bad, cam, 5, s), 0);
  Ellipse e;
  e.cx = 320;
  e.cy = 240;
  e.a = 50;
  e.b = 20;
  sf::CameraModel none;
  EXPECT_EQ(circlePosesFromEllipse(e, none, 5, s), 0);
  EXPECT_EQ(circlePosesFromEllipse(e, cam, 0, s), 0);
  // A circle seen exactly edge-on through the camera centre is no ellipse.
  Ellipse f;
  EXPECT_FALSE(projectCircle(cam, cv::Vec3d(0, 0, 50), cv::Vec3d(1, 0, 0), 5, f) && f.b > 1e-3);
}
