/* Rigid poses (unit quaternion + translation, millimetres) and their validation.
 * A pose of child in parent maps child coordinates to parent: p_parent = q * p_child + t. */
#pragma once

#include <Eigen/Geometry>

#include <string>

namespace sf {
namespace tf {

struct Pose {
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  static Pose identity() { return Pose(); }
  Pose operator*(const Pose &o) const { return {q * o.q, q * o.t + t}; }
  Eigen::Vector3d operator*(const Eigen::Vector3d &p) const { return q * p + t; }
  Pose inverse() const {
    const Eigen::Quaterniond qi = q.conjugate();
    return {qi, -(qi * t)};
  }
  Eigen::Isometry3d isometry() const;
  /* 4x4 row-major matrix, as GstSfRegistration::transform. */
  void toRowMajor(double m[16]) const;
};

/* Linear translation and SLERP rotation between a (s = 0) and b (s = 1). */
Pose interpolate(const Pose &a, const Pose &b, double s);

/* Validation limits: a quaternion is accepted (and renormalised) when | |q|^2 - 1 | is at most
 * kQuaternionTolerance (tf2 uses 1e-2; we are stricter because trackers send unit quaternions
 * in float precision); a matrix is rigid when R^T R = I and det R = 1 within kRigidTolerance and
 * its last row is 0 0 0 1. */
constexpr double kQuaternionTolerance = 1e-3;
constexpr double kRigidTolerance = 1e-4;

/* Builds a pose from a position and a [w x y z] quaternion. Returns false with *why filled when
 * a number is not finite or the quaternion is not unit. */
bool poseFromQuaternion(const double pos[3], const double wxyz[4], Pose *out, std::string *why);
/* Builds a pose from a 4x4 row-major matrix; rejects non-finite and non-rigid (scaled, sheared,
 * reflecting, projective) matrices. The rotation is re-orthonormalised through the quaternion. */
bool poseFromMatrix(const double m[16], Pose *out, std::string *why);

/* Angle between two rotations (degrees). */
double rotationAngleDeg(const Eigen::Quaterniond &a, const Eigen::Quaterniond &b);

} // namespace tf
} // namespace sf
