#include "tf/hand_eye.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include <opencv2/imgproc.hpp>

#include <opencv2/imgproc.hpp>

#include <cmath>

namespace sf {
namespace tf {

static cv::Mat rotMat(const Eigen::Quaterniond &q) {
  cv::Mat m;
  Eigen::Matrix3d r = q.toRotationMatrix();
  cv::eigen2cv(r, m);
  return m;
}

static cv::Mat vecMat(const Eigen::Vector3d &v) {
  return (cv::Mat_<double>(3, 1) << v[0], v[1], v[2]);
}

void handEyeResiduals(const std::vector<HandEyePair> &pairs, const Pose &x, double *rms_t,
                      double *rms_r) {
  std::vector<Pose> boards;
  for (const auto &p : pairs)
    boards.push_back(p.tracker_from_locator * x * p.camera_from_board);
  Eigen::Vector3d mean_t = Eigen::Vector3d::Zero();
  Eigen::Vector4d acc = Eigen::Vector4d::Zero();
  for (const auto &b : boards) {
    mean_t += b.t / double(boards.size());
    Eigen::Vector4d c = b.q.coeffs();
    if (c.dot(boards[0].q.coeffs()) < 0)
      c = -c;
    acc += c;
  }
  Eigen::Quaterniond mean_q(acc[3], acc[0], acc[1], acc[2]);
  mean_q.normalize();
  double st = 0, sr = 0;
  for (const auto &b : boards) {
    st += (b.t - mean_t).squaredNorm();
    const double a = rotationAngleDeg(b.q, mean_q);
    sr += a * a;
  }
  *rms_t = boards.empty() ? 0 : std::sqrt(st / boards.size());
  *rms_r = boards.empty() ? 0 : std::sqrt(sr / boards.size());
}

std::vector<HandEyeResult> calibrateHandEyeAll(const std::vector<HandEyePair> &pairs) {
  static const std::pair<const char *, cv::HandEyeCalibrationMethod> methods[] = {
      {"tsai", cv::CALIB_HAND_EYE_TSAI},
      {"park", cv::CALIB_HAND_EYE_PARK},
      {"horaud", cv::CALIB_HAND_EYE_HORAUD},
      {"andreff", cv::CALIB_HAND_EYE_ANDREFF},
      {"daniilidis", cv::CALIB_HAND_EYE_DANIILIDIS}};
  std::vector<cv::Mat> r_g2b, t_g2b, r_t2c, t_t2c;
  for (const auto &p : pairs) {
    /* OpenCV's gripper->base is the gripper's pose in the base: our tracker <- locator. */
    r_g2b.push_back(rotMat(p.tracker_from_locator.q));
    t_g2b.push_back(vecMat(p.tracker_from_locator.t));
    r_t2c.push_back(rotMat(p.camera_from_board.q));
    t_t2c.push_back(vecMat(p.camera_from_board.t));
  }
  std::vector<HandEyeResult> out;
  for (const auto &m : methods) {
    HandEyeResult r;
    r.method = m.first;
    if (pairs.size() < 3) {
      r.error = "needs at least 3 pose pairs (got " + std::to_string(pairs.size()) + ")";
      out.push_back(r);
      continue;
    }
    try {
      cv::Mat rc, tc;
      cv::calibrateHandEye(r_g2b, t_g2b, r_t2c, t_t2c, rc, tc, m.second);
      Eigen::Matrix3d re;
      cv::cv2eigen(rc, re);
      r.locator_from_camera.q = Eigen::Quaterniond(re).normalized();
      r.locator_from_camera.t =
          Eigen::Vector3d(tc.at<double>(0), tc.at<double>(1), tc.at<double>(2));
      r.ok = r.locator_from_camera.t.allFinite() && r.locator_from_camera.q.coeffs().allFinite();
      if (r.ok)
        handEyeResiduals(pairs, r.locator_from_camera, &r.rms_translation_mm, &r.rms_rotation_deg);
      else
        r.error = "the method returned non-finite numbers (degenerate motions?)";
    } catch (const cv::Exception &e) {
      r.error = e.what();
    }
    out.push_back(r);
  }
  return out;
}

bool chessboardPose(const cv::Mat &image, cv::Size pattern, double square_mm,
                    const CameraModel &camera, Pose *out, double *rms_px, std::string *why) {
  if (image.empty()) {
    *why = "empty image";
    return false;
  }
  if (!camera.valid) {
    *why = "no camera calibration";
    return false;
  }
  cv::Mat gray;
  if (image.channels() == 1)
    gray = image;
  else
    cv::cvtColor(image, gray, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  std::vector<cv::Point2f> corners;
  if (!cv::findChessboardCorners(gray, pattern, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    *why = "chessboard not found";
    return false;
  }
  cv::cornerSubPix(gray, corners, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-3));
  std::vector<cv::Point3f> obj;
  for (int r = 0; r < pattern.height; ++r)
    for (int c = 0; c < pattern.width; ++c)
      obj.emplace_back(float(c * square_mm), float(r * square_mm), 0.f);
  cv::Mat rvec, tvec;
  const cv::Matx33d K = camera.K();
  if (!cv::solvePnP(obj, corners, K, camera.distCoeffs(), rvec, tvec, false,
                    cv::SOLVEPNP_ITERATIVE)) {
    *why = "solvePnP failed";
    return false;
  }
  std::vector<cv::Point2f> proj;
  cv::projectPoints(obj, rvec, tvec, K, camera.distCoeffs(), proj);
  double acc = 0;
  for (size_t i = 0; i < proj.size(); ++i) {
    const cv::Point2f d = proj[i] - corners[i];
    acc += d.dot(d);
  }
  *rms_px = std::sqrt(acc / proj.size());
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d re;
  cv::cv2eigen(R, re);
  out->q = Eigen::Quaterniond(re).normalized();
  out->t = Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  return true;
}

} // namespace tf
} // namespace sf
