// Ellipse in centre/axes/angle form and as a conic, with the conversions between them.
#pragma once

#include <array>
#include <cmath>

#include <opencv2/core.hpp>

namespace sf {
namespace ring {

// Conic A x^2 + B xy + C y^2 + D x + E y + F = 0.
using Conic = std::array<double, 6>;

struct Ellipse {
  double cx = 0, cy = 0; // centre (px)
  double a = 0, b = 0;   // semi-axes, a >= b > 0 (px)
  double theta = 0;      // angle of the major axis from +x towards +y (radians)

  bool valid() const;
  cv::Point2d point(double phi) const;        // c + R(theta) (a cos phi, b sin phi)
  cv::Point2d normal(double phi) const;       // outward unit normal at phase phi
  double phaseOf(const cv::Point2d &p) const; // phase of the ray from the centre through p
  Conic conic() const;
  // Normalised so that a >= b and theta in (-pi/2, pi/2].
  Ellipse normalised() const;
};

// Returns false when the conic is not a real, finite ellipse.
bool conicToEllipse(const Conic &q, Ellipse &e);

// First-order (Sampson) geometric distance of p to the conic: Q(p) / |grad Q(p)|.
inline double sampsonDistance(const Conic &q, double x, double y) {
  const double v = q[0] * x * x + q[1] * x * y + q[2] * y * y + q[3] * x + q[4] * y + q[5];
  const double gx = 2 * q[0] * x + q[1] * y + q[3];
  const double gy = q[1] * x + 2 * q[2] * y + q[4];
  const double g2 = gx * gx + gy * gy;
  return g2 > 0 ? v / std::sqrt(g2) : 1e9;
}

// Exact orthogonal distance from p to the ellipse (signed: > 0 outside), and the foot's phase.
double orthogonalDistance(const Ellipse &e, const cv::Point2d &p, double *phase = nullptr);

// orthogonalDistance for many points of one ellipse (the rotation computed once), with the
// foot's phase as (cos, sin) (optional: both or neither).
class EllipseDistance {
public:
  explicit EllipseDistance(const Ellipse &e)
      : e_(e), c_(std::cos(e.theta)), s_(std::sin(e.theta)) {}
  double operator()(const cv::Point2d &p, double *cos_phi = nullptr,
                    double *sin_phi = nullptr) const;
  // operator() for p[0..n): d[i] and the foot phases (cos_phi, sin_phi: both or neither). With
  // simd, 4 points at a time in AVX2 where the CPU has it (no FMA, operator()'s operations in
  // its order: bit-identical; a group with a point on an axis or on the ellipse goes through
  // operator()).
  void many(const cv::Point2d *p, int n, double *d, double *cos_phi, double *sin_phi,
            bool simd = true) const;

private:
  Ellipse e_;
  double c_, s_;
};

} // namespace ring
} // namespace sf
