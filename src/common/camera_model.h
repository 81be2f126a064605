// Pinhole camera with OpenCV's 5-coefficient distortion, loaded from calibration files.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace sf {

struct CameraModel {
  bool valid = false;
  int width = 0; // image size the intrinsics refer to (0 = unknown)
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> dist{{0, 0, 0, 0, 0}}; // k1 k2 p1 p2 k3

  cv::Matx33d K() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }
  cv::Mat distCoeffs() const { return cv::Mat(1, 5, CV_64F, const_cast<double *>(dist.data())); }
  bool hasDistortion() const;

  // A camera with a horizontal field of view (degrees), principal point at the image centre.
  static CameraModel fromFov(int width, int height, double hfov_deg);

  // Same camera for an image scaled by (sx, sy) (videoscale) or cropped by (dx, dy).
  CameraModel scaled(double sx, double sy) const;
  CameraModel cropped(double dx, double dy) const;

  // Pixel <-> normalised coordinates. Pixel centres are at +0.5 (pixel (0,0) covers [0,1)^2);
  // the intrinsics use OpenCV's convention where pixel (0,0)'s centre is at 0, so convert.
  cv::Point2d project(const cv::Point3d &p) const; // with distortion
  cv::Point2d distort(const cv::Point2d &normalised) const;
  cv::Point2d undistortPixel(const cv::Point2d &px) const; // -> undistorted pixel
  void undistortPixels(const std::vector<cv::Point2f> &in, std::vector<cv::Point2f> &out) const;
};

// Loads an OpenCV calibration file (cv::FileStorage YAML/XML/JSON as written by
// cv::FileStorage, calibration samples and gst-plugins-bad's cameracalibrate) or a ROS
// camera_info YAML. Throws std::runtime_error with a message naming the file and the field.
CameraModel loadCameraModel(const std::string &path);

// Parses the same formats from a string held in memory (e.g. a property value).
CameraModel parseCameraModel(const std::string &text, const std::string &what = "calibration");

// Writes an OpenCV-format YAML calibration (camera_matrix, distortion_coefficients, size).
void saveCameraModel(const CameraModel &cam, const std::string &path);

} // namespace sf
