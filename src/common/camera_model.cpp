#include "common/camera_model.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <opencv2/calib3d.hpp>

namespace sf {

bool CameraModel::hasDistortion() const {
  for (double d : dist)
    if (d != 0.0)
      return true;
  return false;
}

CameraModel CameraModel::fromFov(int width, int height, double hfov_deg) {
  CameraModel c;
  c.valid = true;
  c.width = width;
  c.height = height;
  c.fx = c.fy = 0.5 * width / std::tan(0.5 * hfov_deg * CV_PI / 180.0);
  c.cx = 0.5 * width - 0.5; // OpenCV convention: centre of pixel 0 is 0
  c.cy = 0.5 * height - 0.5;
  return c;
}

CameraModel CameraModel::scaled(double sx, double sy) const {
  CameraModel c = *this;
  c.fx *= sx;
  c.fy *= sy;
  // Scaling maps the pixel-edge coordinate u' = s*u; OpenCV's centre-based cx = u - 0.5.
  c.cx = (cx + 0.5) * sx - 0.5;
  c.cy = (cy + 0.5) * sy - 0.5;
  c.width = static_cast<int>(std::lround(width * sx));
  c.height = static_cast<int>(std::lround(height * sy));
  return c;
}

CameraModel CameraModel::cropped(double dx, double dy) const {
  CameraModel c = *this;
  c.cx -= dx;
  c.cy -= dy;
  return c;
}

cv::Point2d CameraModel::distort(const cv::Point2d &n) const {
  const double x = n.x, y = n.y, r2 = x * x + y * y;
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
  const double yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
  return {xd, yd};
}

cv::Point2d CameraModel::project(const cv::Point3d &p) const {
  const cv::Point2d d = distort({p.x / p.z, p.y / p.z});
  return {fx * d.x + cx + 0.5, fy * d.y + cy + 0.5};
}

cv::Point2d CameraModel::undistortPixel(const cv::Point2d &px) const {
  std::vector<cv::Point2f> in{cv::Point2f(float(px.x), float(px.y))}, out;
  undistortPixels(in, out);
  return {out[0].x, out[0].y};
}

void CameraModel::undistortPixels(const std::vector<cv::Point2f> &in,
                                  std::vector<cv::Point2f> &out) const {
  if (!hasDistortion() || in.empty()) {
    out = in;
    return;
  }
  std::vector<cv::Point2f> shifted(in.size());
  for (size_t i = 0; i < in.size(); ++i)
    shifted[i] = in[i] - cv::Point2f(0.5f, 0.5f);
  // P = K keeps the result in pixels. OpenCV's default of 5 iterations leaves ~0.1 px errors
  // near the corners of strongly distorted endoscope images; 20 iterations converge.
  cv::undistortPoints(shifted, out, cv::Mat(K()), distCoeffs(), cv::noArray(), cv::Mat(K()),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 1e-9));
  for (auto &p : out)
    p += cv::Point2f(0.5f, 0.5f);
}

namespace {

[[noreturn]] void fail(const std::string &what, const std::string &msg) {
  throw std::runtime_error(what + ": " + msg);
}

cv::Mat readMatrixNode(const cv::FileNode &n) {
  cv::Mat m;
  if (n.empty())
    return m;
  if (n.isMap() && !n["data"].empty() && n["dt"].empty()) {
    // ROS camera_info style: {rows, cols, data: [...]}
    int rows = (int)n["rows"], cols = (int)n["cols"];
    std::vector<double> data;
    n["data"] >> data;
    if (rows <= 0 || cols <= 0 || (size_t)(rows * cols) != data.size())
      return cv::Mat();
    return cv::Mat(rows, cols, CV_64F, data.data()).clone();
  }
  if (n.isSeq()) {
    std::vector<double> data;
    n >> data;
    return cv::Mat(data, true).reshape(1, 1);
  }
  n >> m;
  if (!m.empty())
    m.convertTo(m, CV_64F);
  return m;
}

cv::FileNode firstOf(const cv::FileStorage &fs, std::initializer_list<const char *> keys) {
  for (const char *k : keys) {
    cv::FileNode n = fs[k];
    if (!n.empty())
      return n;
  }
  return cv::FileNode();
}

CameraModel fromStorage(cv::FileStorage &fs, const std::string &what) {
  CameraModel c;
  cv::Mat K = readMatrixNode(firstOf(fs, {"camera_matrix", "cameraMatrix", "K"}));
  if (K.empty())
    fail(what, "no camera matrix (expected field 'camera_matrix' or 'cameraMatrix')");
  if (K.rows * K.cols != 9)
    fail(what, "field 'camera_matrix' must be 3x3");
  K = K.reshape(1, 3);
  c.fx = K.at<double>(0, 0);
  c.fy = K.at<double>(1, 1);
  c.cx = K.at<double>(0, 2);
  c.cy = K.at<double>(1, 2);
  if (!(std::isfinite(c.fx) && std::isfinite(c.fy) && c.fx > 0 && c.fy > 0))
    fail(what, "field 'camera_matrix': focal lengths must be finite and positive");
  if (!(std::isfinite(c.cx) && std::isfinite(c.cy)))
    fail(what, "field 'camera_matrix': principal point is not finite");
  cv::Mat D =
      readMatrixNode(firstOf(fs, {"distortion_coefficients", "distCoeffs", "dist_coeffs", "D"}));
  if (!D.empty()) {
    D = D.reshape(1, 1);
    if (D.cols < 4 || D.cols > 14)
      fail(what, "field 'distortion_coefficients' must have 4 to 14 values");
    for (int i = 5; i < D.cols; ++i)
      if (D.at<double>(0, i) != 0.0)
        fail(what, "field 'distortion_coefficients': only the k1 k2 p1 p2 k3 model is supported");
    for (int i = 0; i < std::min(5, D.cols); ++i) {
      c.dist[i] = D.at<double>(0, i);
      if (!std::isfinite(c.dist[i]))
        fail(what, "field 'distortion_coefficients' holds a non-finite value");
    }
  }
  cv::FileNode w = firstOf(fs, {"image_width", "imageWidth"});
  cv::FileNode h = firstOf(fs, {"image_height", "imageHeight"});
  if (!w.empty() && !h.empty()) {
    c.width = (int)w;
    c.height = (int)h;
  } else {
    cv::FileNode sz = firstOf(fs, {"image_size", "imageSize"});
    if (!sz.empty() && sz.isSeq() && sz.size() == 2) {
      c.width = (int)sz[0];
      c.height = (int)sz[1];
    }
  }
  if (c.width < 0 || c.height < 0)
    fail(what, "fields 'image_width'/'image_height' must not be negative");
  c.valid = true;
  return c;
}

} // namespace

CameraModel parseCameraModel(const std::string &text, const std::string &what) {
  std::string body = text;
  // ROS camera_info YAML has no "%YAML:1.0" directive, which OpenCV's YAML reader needs.
  const bool looksXml =
      body.find("<?xml") != std::string::npos || body.find("<opencv_storage") != std::string::npos;
  const bool looksJson = !body.empty() && body.find_first_not_of(" \t\r\n") != std::string::npos &&
                         body[body.find_first_not_of(" \t\r\n")] == '{';
  if (!looksXml && !looksJson && body.rfind("%YAML", 0) != 0)
    body = "%YAML:1.0\n" + body;
  cv::FileStorage fs;
  try {
    fs.open(body, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception &e) {
    fail(what, std::string("not a readable OpenCV/ROS calibration file (") + e.err + ")");
  }
  if (!fs.isOpened())
    fail(what, "not a readable OpenCV/ROS calibration file");
  try {
    return fromStorage(fs, what);
  } catch (const cv::Exception &e) {
    // Truncated or mistyped matrices make OpenCV's readers assert.
    fail(what, std::string("malformed calibration field (") + e.err + ")");
  }
}

CameraModel loadCameraModel(const std::string &path) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    fail(path, "cannot open the calibration file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseCameraModel(ss.str(), path);
}

void saveCameraModel(const CameraModel &cam, const std::string &path) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened())
    fail(path, "cannot write the calibration file");
  fs << "image_width" << cam.width << "image_height" << cam.height;
  fs << "camera_matrix" << cv::Mat(cam.K());
  fs << "distortion_coefficients" << cam.distCoeffs();
}

} // namespace sf
