// Camera model: calibration file formats, errors that name the field, pixel conventions.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>

#include <opencv2/core.hpp>

#include "common/camera_model.h"

namespace {

std::string tmpPath(const char *name) {
  return std::string(testing::TempDir()) + "/" + name;
}

void writeFile(const std::string &path, const std::string &text) {
  std::ofstream(path) << text;
}

std::string errorOf(const std::string &text) {
  try {
    sf::parseCameraModel(text, "cal.yaml");
  } catch (const std::runtime_error &e) {
    return e.what();
  }
  return "";
}

} // namespace

TEST(CameraModel, ReadsWhatOpenCvWrites) {
  sf::CameraModel c;
  c.valid = true;
  c.width = 1920;
  c.height = 1080;
  c.fx = 1400.5;
  c.fy = 1399.25;
  c.cx = 959.5;
  c.cy = 539.5;
  c.dist = {-0.2, 0.05, 0.001, -0.002, 0.01};
  for (const char *ext : {"yaml", "xml", "json"}) {
    const std::string p = tmpPath((std::string("cal.") + ext).c_str());
    sf::saveCameraModel(c, p);
    sf::CameraModel r = sf::loadCameraModel(p);
    EXPECT_TRUE(r.valid) << ext;
    EXPECT_EQ(r.width, 1920) << ext;
    EXPECT_EQ(r.height, 1080) << ext;
    EXPECT_DOUBLE_EQ(r.fx, c.fx) << ext;
    EXPECT_DOUBLE_EQ(r.fy, c.fy) << ext;
    EXPECT_DOUBLE_EQ(r.cx, c.cx) << ext;
    EXPECT_DOUBLE_EQ(r.cy, c.cy) << ext;
    for (int i = 0; i < 5; ++i)
      EXPECT_DOUBLE_EQ(r.dist[i], c.dist[i]) << ext;
  }
}

TEST(CameraModel, ReadsRosCameraInfo) {
  const std::string ros = R"(image_width: 1280
image_height: 720
camera_name: endoscope
camera_matrix:
  rows: 3
  cols: 3
  data: [1000.0, 0.0, 640.0, 0.0, 1001.0, 360.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.1, 0.01, 0.0, 0.0, 0.0]
)";
  const std::string p = tmpPath("ros.yaml");
  writeFile(p, ros);
  sf::CameraModel r = sf::loadCameraModel(p);
  EXPECT_EQ(r.width, 1280);
  EXPECT_EQ(r.height, 720);
  EXPECT_DOUBLE_EQ(r.fx, 1000.0);
  EXPECT_DOUBLE_EQ(r.fy, 1001.0);
  EXPECT_DOUBLE_EQ(r.cx, 640.0);
  EXPECT_DOUBLE_EQ(r.dist[0], -0.1);
}

TEST(CameraModel, ReadsCameraCalibrateStyleKeys) {
  // gst-plugins-bad's cameracalibrate writes cameraMatrix / distCoeffs in XML.
  cv::FileStorage fs(".xml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "cameraMatrix" << cv::Mat(cv::Matx33d(800, 0, 320, 0, 800, 240, 0, 0, 1));
  fs << "distCoeffs" << cv::Mat(cv::Matx<double, 1, 5>(0.1, 0, 0, 0, 0));
  const std::string xml = fs.releaseAndGetString();
  sf::CameraModel r = sf::parseCameraModel(xml);
  EXPECT_DOUBLE_EQ(r.fx, 800);
  EXPECT_DOUBLE_EQ(r.dist[0], 0.1);
  EXPECT_EQ(r.width, 0); // unknown size: the element takes it from the caps
}

TEST(CameraModel, ErrorsNameTheProblem) {
  EXPECT_NE(errorOf("%YAML:1.0\nfoo: 1\n").find("camera_matrix"), std::string::npos);
  EXPECT_NE(errorOf("this is : not [ yaml").find("cal.yaml"), std::string::npos);
  EXPECT_NE(errorOf("%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 2\n  cols: 2\n  dt: d\n"
                    "  data: [1, 0, 0, 1]\n")
                .find("3x3"),
            std::string::npos);
  EXPECT_NE(errorOf("%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
                    "  data: [-5, 0, 1, 0, 5, 1, 0, 0, 1]\n")
                .find("positive"),
            std::string::npos);
  EXPECT_NE(errorOf("%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
                    "  data: [5, 0, 1, 0, 5, 1, 0, 0, 1]\ndistortion_coefficients: [1, 2]\n")
                .find("distortion_coefficients"),
            std::string::npos);
  EXPECT_THROW(sf::loadCameraModel("/nonexistent/cal.yaml"), std::runtime_error);
  // An empty or truncated file must fail, not yield a zero camera.
  EXPECT_FALSE(errorOf("").empty());
  EXPECT_FALSE(errorOf("%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n").empty());
}

TEST(CameraModel, ProjectUsesEdgeBasedPixels) {
  auto c = sf::CameraModel::fromFov(640, 480, 90.0);
  // A point on the optical axis lands in the middle of the image: x = 320 edge-based.
  const cv::Point2d p = c.project({0, 0, 100});
  EXPECT_NEAR(p.x, 320.0, 1e-12);
  EXPECT_NEAR(p.y, 240.0, 1e-12);
  EXPECT_NEAR(c.fx, 320.0, 1e-9); // 90 degrees: f = w / 2
}

TEST(CameraModel, ScaleAndCropKeepProjectionsConsistent) {
  auto c = sf::CameraModel::fromFov(640, 480, 70.0);
  c.cx += 3.25;
  c.cy -= 1.5;
  const cv::Point3d X(12, -7, 80);
  const cv::Point2d p = c.project(X);
  const auto s = c.scaled(0.5, 0.25);
  const cv::Point2d ps = s.project(X);
  EXPECT_NEAR(ps.x, p.x * 0.5, 1e-9);
  EXPECT_NEAR(ps.y, p.y * 0.25, 1e-9);
  EXPECT_EQ(s.width, 320);
  EXPECT_EQ(s.height, 120);
  const auto k = c.cropped(100, 40);
  const cv::Point2d pk = k.project(X);
  EXPECT_NEAR(pk.x, p.x - 100, 1e-9);
  EXPECT_NEAR(pk.y, p.y - 40, 1e-9);
}

TEST(CameraModel, UndistortInvertsDistort) {
  auto c = sf::CameraModel::fromFov(1280, 720, 80.0);
  c.dist = {-0.25, 0.08, 0.001, -0.0005, -0.01};
  for (double x = -20; x <= 20; x += 10)
    for (double y = -10; y <= 10; y += 10) {
      const cv::Point3d X(x, y, 60);
      const cv::Point2d d = c.project(X);
      const cv::Point2d u = c.undistortPixel(d);
      sf::CameraModel ideal = c;
      ideal.dist = {0, 0, 0, 0, 0};
      const cv::Point2d e = ideal.project(X);
      EXPECT_NEAR(u.x, e.x, 0.02);
      EXPECT_NEAR(u.y, e.y, 0.02);
    }
}
