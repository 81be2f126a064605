#include "ring/circle_pose.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace sf {
namespace ring {

cv::Point2d projectUndistorted(const CameraModel &cam, const cv::Vec3d &p) {
  return {cam.fx * p[0] / p[2] + cam.cx + 0.5, cam.fy * p[1] / p[2] + cam.cy + 0.5};
}

double axisAngleDeg(const cv::Vec3d &a, const cv::Vec3d &b) {
  const double c = std::abs(a.dot(b)) / (cv::norm(a) * cv::norm(b));
  return std::acos(std::min(1.0, c)) * 180.0 / CV_PI;
}

int circlePosesFromEllipse(const Ellipse &e, const CameraModel &cam, double radius,
                           CirclePose out[2]) {
  if (!e.valid() || !cam.valid || !(radius > 0))
    return 0;
  // Conic in OpenCV (centre-based) pixels, then in normalised coordinates: Q = K^T C K.
  Ellipse ec = e;
  ec.cx -= 0.5;
  ec.cy -= 0.5;
  const Conic q = ec.conic();
  Eigen::Matrix3d C;
  C << q[0], q[1] / 2, q[3] / 2, q[1] / 2, q[2], q[4] / 2, q[3] / 2, q[4] / 2, q[5];
  Eigen::Matrix3d K;
  K << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1;
  Eigen::Matrix3d Q = K.transpose() * C * K;
  Q /= Q.norm();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Q);
  if (es.info() != Eigen::Success)
    return 0;
  Eigen::Vector3d l = es.eigenvalues();
  Eigen::Matrix3d V = es.eigenvectors();
  // Make two eigenvalues positive, one negative.
  int npos = (l.array() > 0).count();
  if (npos == 1) {
    l = -l;
    npos = 2;
  }
  if (npos != 2)
    return 0;
  // Order: l1 >= l2 > 0 > l3.
  int i3 = 0;
  for (int i = 0; i < 3; ++i)
    if (l(i) < 0)
      i3 = i;
  int i1 = -1, i2 = -1;
  for (int i = 0; i < 3; ++i) {
    if (i == i3)
      continue;
    if (i1 < 0 || l(i) > l(i1)) {
      i2 = i1;
      i1 = i;
    } else {
      i2 = i;
    }
  }
  if (i2 < 0 || i1 < 0)
    return 0;
  if (l(i2) > l(i1))
    std::swap(i1, i2);
  const double l1 = l(i1), l2 = l(i2), l3 = l(i3);
  Eigen::Matrix3d R;
  R.col(0) = V.col(i1);
  R.col(1) = V.col(i2);
  R.col(2) = V.col(i3);
  const double g = std::sqrt(std::max(0.0, (l2 - l3) / (l1 - l3)));
  const double h = std::sqrt(std::max(0.0, (l1 - l2) / (l1 - l3)));
  const double d = radius * l2 / std::sqrt(-l1 * l3); // distance of the plane from the camera
  for (int k = 0; k < 2; ++k) {
    const double sg = k == 0 ? 1.0 : -1.0;
    const double s = sg * h, c = g;
    // Plane normal (s, 0, c) in the eigen frame; circle centre at x' = -d c s (l1-l3)/l2 in the
    // frame rotated about the second axis, at height d along the normal.
    const double xr = -d * c * s * (l1 - l3) / l2;
    Eigen::Vector3d n(s, 0, c), ctr(xr * c + d * s, 0, -xr * s + d * c);
    n = R * n;
    ctr = R * ctr;
    if (ctr.z() < 0) {
      ctr = -ctr;
      n = -n;
    }
    if (n.dot(ctr) < 0)
      n = -n;
    out[k].center = cv::Vec3d(ctr.x(), ctr.y(), ctr.z());
    out[k].normal = cv::normalize(cv::Vec3d(n.x(), n.y(), n.z()));
  }
  return 2;
}

bool projectCircle(const CameraModel &cam, const cv::Vec3d &center, const cv::Vec3d &normal,
                   double radius, Ellipse &out) {
  const cv::Vec3d n = cv::normalize(normal);
  cv::Vec3d u = std::abs(n[0]) < 0.9 ? n.cross(cv::Vec3d(1, 0, 0)) : n.cross(cv::Vec3d(0, 1, 0));
  u = cv::normalize(u);
  const cv::Vec3d v = n.cross(u);
  Eigen::Matrix3d K, M;
  K << cam.fx, 0, cam.cx + 0.5, 0, cam.fy, cam.cy + 0.5, 0, 0, 1; // edge-based pixels
  M << u[0], v[0], center[0], u[1], v[1], center[1], u[2], v[2], center[2];
  const Eigen::Matrix3d H = K * M;
  if (std::abs(H.determinant()) < 1e-12)
    return false;
  const Eigen::Matrix3d Hi = H.inverse();
  const Eigen::Matrix3d C0 = Eigen::Vector3d(1, 1, -radius * radius).asDiagonal();
  const Eigen::Matrix3d C = Hi.transpose() * C0 * Hi;
  return conicToEllipse({C(0, 0), 2 * C(0, 1), C(1, 1), 2 * C(0, 2), 2 * C(1, 2), C(2, 2)}, out);
}

} // namespace ring
} // namespace sf
