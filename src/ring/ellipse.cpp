#include "ring/ellipse.h"

#include <algorithm>
#include <cmath>

namespace sf {
namespace ring {

bool Ellipse::valid() const {
  return std::isfinite(cx) && std::isfinite(cy) && std::isfinite(a) && std::isfinite(b) &&
         std::isfinite(theta) && a > 0 && b > 0;
}

cv::Point2d Ellipse::point(double phi) const {
  const double c = std::cos(theta), s = std::sin(theta);
  const double x = a * std::cos(phi), y = b * std::sin(phi);
  return {cx + c * x - s * y, cy + s * x + c * y};
}

cv::Point2d Ellipse::normal(double phi) const {
  const double c = std::cos(theta), s = std::sin(theta);
  const double nx = b * std::cos(phi), ny = a * std::sin(phi);
  const double l = std::hypot(nx, ny);
  return {(c * nx - s * ny) / l, (s * nx + c * ny) / l};
}

double Ellipse::phaseOf(const cv::Point2d &p) const {
  const double c = std::cos(theta), s = std::sin(theta);
  const double dx = p.x - cx, dy = p.y - cy;
  const double u = c * dx + s * dy, v = -s * dx + c * dy;
  return std::atan2(v / b, u / a);
}

Conic Ellipse::conic() const {
  const double c = std::cos(theta), s = std::sin(theta);
  const double ia2 = 1.0 / (a * a), ib2 = 1.0 / (b * b);
  const double A = c * c * ia2 + s * s * ib2;
  const double B = 2 * c * s * (ia2 - ib2);
  const double C = s * s * ia2 + c * c * ib2;
  const double D = -2 * A * cx - B * cy;
  const double E = -B * cx - 2 * C * cy;
  const double F = A * cx * cx + B * cx * cy + C * cy * cy - 1.0;
  return {A, B, C, D, E, F};
}

Ellipse Ellipse::normalised() const {
  Ellipse e = *this;
  if (e.b > e.a) {
    std::swap(e.a, e.b);
    e.theta += CV_PI / 2;
  }
  e.theta = std::remainder(e.theta, CV_PI);
  if (e.theta <= -CV_PI / 2)
    e.theta += CV_PI;
  return e;
}

bool conicToEllipse(const Conic &q, Ellipse &e) {
  double A = q[0], B = q[1], C = q[2], D = q[3], E = q[4], F = q[5];
  const double disc = B * B - 4 * A * C;
  if (!(disc < 0))
    return false;
  // Centre: gradient zero.
  const double cx = (2 * C * D - B * E) / disc;
  const double cy = (2 * A * E - B * D) / disc;
  // Value at the centre; the ellipse is (p-c)^T M (p-c) = -F0.
  const double F0 = A * cx * cx + B * cx * cy + C * cy * cy + D * cx + E * cy + F;
  if (!std::isfinite(F0) || F0 == 0)
    return false;
  if (F0 > 0) {
    A = -A;
    B = -B;
    C = -C;
  }
  const double k = std::abs(F0);
  // M = [[A, B/2], [B/2, C]] / k must be positive definite.
  const double m00 = A / k, m01 = B / (2 * k), m11 = C / k;
  const double tr = m00 + m11, det = m00 * m11 - m01 * m01;
  if (!(tr > 0 && det > 0))
    return false;
  const double d = std::sqrt(std::max(0.0, tr * tr / 4 - det));
  const double l1 = tr / 2 - d, l2 = tr / 2 + d; // l1 <= l2: major axis belongs to l1
  if (!(l1 > 0))
    return false;
  e.cx = cx;
  e.cy = cy;
  e.a = 1.0 / std::sqrt(l1);
  e.b = 1.0 / std::sqrt(l2);
  // Eigenvector of l1.
  double vx, vy;
  if (std::abs(m01) > 1e-300) {
    vx = l1 - m11;
    vy = m01;
  } else if (m00 <= m11) {
    vx = 1;
    vy = 0;
  } else {
    vx = 0;
    vy = 1;
  }
  e.theta = std::atan2(vy, vx);
  e = e.normalised();
  return e.valid();
}

double EllipseDistance::operator()(const cv::Point2d &p, double *cos_phi, double *sin_phi) const {
  // Eberly's robust method: in the ellipse frame (first quadrant, a >= b) the foot point solves
  // (a u / (s + a^2))^2 + (b v / (s + b^2))^2 = 1 (scaled here), found by bisection, which is
  // safe for points inside the ellipse where Newton on the angle converges to wrong roots.
  const double dx = p.x - e_.cx, dy = p.y - e_.cy;
  double u = c_ * dx + s_ * dy, v = -s_ * dx + c_ * dy;
  double a = e_.a, b = e_.b;
  const bool swapped = b > a;
  if (swapped) {
    std::swap(a, b);
    std::swap(u, v);
  }
  const double y0 = std::abs(u);
  // A point within rounding of the major axis is taken as on it: there the root lies within
  // ~1e-16 of s = -1 and x1 = y1 / (s + 1) was garbage (feet off the ellipse, distances wrong by
  // pixels for points inside the ellipse on its axis, test_ellipse_fit).
  const double y1 = std::abs(v) < 1e-10 * b ? 0.0 : std::abs(v);
  double x0, x1;
  if (y1 > 0) {
    if (y0 > 0) {
      const double z0 = y0 / a, z1 = y1 / b, g = z0 * z0 + z1 * z1 - 1;
      if (g != 0) {
        const double r0 = (a / b) * (a / b), n0 = r0 * z0;
        double s0 = z1 - 1, s1 = g < 0 ? 0 : std::hypot(n0, z1) - 1;
        // Newton inside the bracket: G is convex and decreasing on (-1, inf), so Newton from
        // a point left of the root (G >= 0) climbs monotonically onto it, quadratically near
        // it; from the right its first step lands left of it. It starts at s = 0 (the root of
        // a point on the ellipse, so ~3 steps for the near points that every fit evaluates,
        // where the left end of the bracket took ~6-9), or at the nearer end of the bracket
        // when 0 is outside it. A step that leaves the bracket (rounding) falls back to
        // bisection.
        double sm = std::clamp(0.0, s0, s1);
        for (int it = 0; it < 100; ++it) {
          const double q0 = n0 / (sm + r0), q1 = z1 / (sm + 1);
          const double gg = q0 * q0 + q1 * q1 - 1;
          if (gg > 0)
            s0 = sm;
          else if (gg < 0)
            s1 = sm;
          else
            break;
          const double dg = -2 * (q0 * q0 / (sm + r0) + q1 * q1 / (sm + 1));
          double sn = dg < 0 ? sm - gg / dg : 0.5 * (s0 + s1);
          if (!(sn > s0 && sn < s1))
            sn = 0.5 * (s0 + s1);
          if (std::abs(sn - sm) <= 1e-15 * (1 + std::abs(sm)) || sn == s0 || sn == s1)
            break;
          sm = sn;
        }
        x0 = r0 * y0 / (sm + r0);
        x1 = y1 / (sm + 1);
      } else {
        x0 = y0;
        x1 = y1;
      }
    } else {
      x0 = 0;
      x1 = b;
    }
  } else {
    const double numer = a * y0, denom = a * a - b * b;
    if (numer < denom) {
      const double xd = numer / denom;
      x0 = a * xd;
      x1 = b * std::sqrt(std::max(0.0, 1 - xd * xd));
    } else {
      x0 = a;
      x1 = 0;
    }
  }
  const double ex = x0 - y0, ey = x1 - y1;
  const double dist = std::sqrt(ex * ex + ey * ey);
  const bool outside = (y0 * y0) / (a * a) + (y1 * y1) / (b * b) > 1.0;
  if (cos_phi && sin_phi) {
    // The foot's phase as a unit vector (cos, sin) = (fu / a, fv / b), normalised.
    double fu = u < 0 ? -x0 : x0, fv = v < 0 ? -x1 : x1;
    if (swapped)
      std::swap(fu, fv);
    const double cu = fu / e_.a, sv = fv / e_.b, l = std::sqrt(cu * cu + sv * sv);
    *cos_phi = l > 0 ? cu / l : 1;
    *sin_phi = l > 0 ? sv / l : 0;
  }
  return outside ? dist : -dist;
}

double orthogonalDistance(const Ellipse &e, const cv::Point2d &p, double *phase) {
  double cp, sp;
  const double d = EllipseDistance(e)(p, phase ? &cp : nullptr, phase ? &sp : nullptr);
  if (phase)
    *phase = std::atan2(sp, cp);
  return d;
}

} // namespace ring
} // namespace sf
