#include "tf/rigid_pose.h"

#include <cmath>

namespace sf {
namespace tf {

Eigen::Isometry3d Pose::isometry() const {
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.linear() = q.toRotationMatrix();
  iso.translation() = t;
  return iso;
}

void Pose::toRowMajor(double m[16]) const {
  const Eigen::Matrix3d r = q.toRotationMatrix();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      m[4 * i + j] = r(i, j);
    m[4 * i + 3] = t[i];
  }
  m[12] = m[13] = m[14] = 0.0;
  m[15] = 1.0;
}

Pose interpolate(const Pose &a, const Pose &b, double s) {
  Pose p;
  p.t = a.t + s * (b.t - a.t);
  p.q = a.q.slerp(s, b.q); /* Eigen's slerp takes the shorter arc (q and -q are one rotation) */
  return p;
}

static bool allFinite(const double *v, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i]))
      return false;
  return true;
}

bool poseFromQuaternion(const double pos[3], const double wxyz[4], Pose *out, std::string *why) {
  if (!allFinite(pos, 3) || !allFinite(wxyz, 4)) {
    *why = "position or quaternion is not a finite number";
    return false;
  }
  Eigen::Quaterniond q(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
  const double n2 = q.squaredNorm();
  if (std::abs(n2 - 1.0) > kQuaternionTolerance) {
    *why = "quaternion is not unit (|q|^2 = " + std::to_string(n2) + ")";
    return false;
  }
  q.normalize();
  out->q = q;
  out->t = Eigen::Vector3d(pos[0], pos[1], pos[2]);
  return true;
}

bool poseFromMatrix(const double m[16], Pose *out, std::string *why) {
  if (!allFinite(m, 16)) {
    *why = "matrix has a non-finite element";
    return false;
  }
  if (std::abs(m[12]) > kRigidTolerance || std::abs(m[13]) > kRigidTolerance ||
      std::abs(m[14]) > kRigidTolerance || std::abs(m[15] - 1.0) > kRigidTolerance) {
    *why = "matrix last row is not 0 0 0 1";
    return false;
  }
  Eigen::Matrix3d r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      r(i, j) = m[4 * i + j];
  const double orth = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = r.determinant();
  if (orth > kRigidTolerance || std::abs(det - 1.0) > kRigidTolerance) {
    *why = "matrix is not a rigid transform (max |R^T R - I| = " + std::to_string(orth) +
           ", det R = " + std::to_string(det) + ")";
    return false;
  }
  out->q = Eigen::Quaterniond(r).normalized();
  out->t = Eigen::Vector3d(m[3], m[7], m[11]);
  return true;
}

double rotationAngleDeg(const Eigen::Quaterniond &a, const Eigen::Quaterniond &b) {
  return a.angularDistance(b) * 180.0 / M_PI;
}

} // namespace tf
} // namespace sf
