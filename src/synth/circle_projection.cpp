#include "synth/circle_projection.h"

#include <cmath>

namespace sf::synth {

cv::Matx33d circleConicNormalised(const cv::Vec3d &c, const cv::Vec3d &n, double r) {
  // A ray X = l m meets the plane n.X = d at X = d m / (n.m); it is inside the circle when
  // |d m - (n.m) c|^2 < r^2 (n.m)^2, a quadratic form in m.
  const double d = n.dot(c);
  const cv::Matx33d I = cv::Matx33d::eye();
  const cv::Matx33d cn = cv::Matx31d(c) * cv::Matx13d(n(0), n(1), n(2));
  const cv::Matx33d nn = cv::Matx31d(n) * cv::Matx13d(n(0), n(1), n(2));
  return d * d * I - d * (cn + cn.t()) + (c.dot(c) - r * r) * nn;
}

ProjectedEllipse ellipseFromConic(const cv::Matx33d &Cin) {
  ProjectedEllipse e;
  cv::Matx33d C = Cin;
  const double A = C(0, 0), B = C(0, 1), Cc = C(1, 1);
  const double det2 = A * Cc - B * B;
  e.conic = Cin;
  if (!(det2 > 0))
    return e;
  const double gx = C(0, 2), gy = C(1, 2);
  const double x0 = (-Cc * gx + B * gy) / det2;
  const double y0 = (B * gx - A * gy) / det2;
  const double q0 = gx * x0 + gy * y0 + C(2, 2);
  // Eigenvalues of the 2x2 part.
  const double tr = A + Cc, disc = std::sqrt(std::max(0.0, 0.25 * (A - Cc) * (A - Cc) + B * B));
  const double l1 = 0.5 * tr - disc, l2 = 0.5 * tr + disc; // |l1| <= |l2| when both > 0
  double lmin = l1, lmax = l2;
  if (tr < 0) { // both negative: flip so that the smaller magnitude is the major axis
    lmin = l2;
    lmax = l1;
  }
  if (!(-q0 / lmin > 0) || !(-q0 / lmax > 0))
    return e;
  e.cx = x0;
  e.cy = y0;
  e.a = std::sqrt(-q0 / lmin);
  e.b = std::sqrt(-q0 / lmax);
  // Eigenvector of lmin: (B, lmin - A) or (lmin - Cc, B), whichever is better conditioned.
  double vx = B, vy = lmin - A;
  const double wx = lmin - Cc, wy = B;
  if (std::hypot(wx, wy) > std::hypot(vx, vy)) {
    vx = wx;
    vy = wy;
  }
  if (std::hypot(vx, vy) == 0) { // a circle: any direction
    vx = 1;
    vy = 0;
  }
  double ang = std::atan2(vy, vx) * 180.0 / CV_PI;
  if (ang < 0)
    ang += 180.0;
  if (ang >= 180.0)
    ang -= 180.0;
  e.angle_deg = ang;
  e.valid = std::isfinite(e.a) && std::isfinite(e.b) && std::isfinite(e.cx) && std::isfinite(e.cy);
  return e;
}

ProjectedEllipse projectCircle(const cv::Vec3d &c, const cv::Vec3d &n_in, double r,
                               const CameraModel &cam) {
  const cv::Vec3d n = n_in / cv::norm(n_in);
  const cv::Matx33d Cn = circleConicNormalised(c, n, r);
  // m = K^-1 (u - 0.5, v - 0.5, 1): edge-based pixels to normalised coordinates.
  const cv::Matx33d A(1.0 / cam.fx, 0, -(cam.cx + 0.5) / cam.fx, 0, 1.0 / cam.fy,
                      -(cam.cy + 0.5) / cam.fy, 0, 0, 1);
  cv::Matx33d C = A.t() * Cn * A;
  // Scale for numerical comfort (the conic is homogeneous; keep the sign).
  double mx = 0;
  for (int i = 0; i < 9; ++i)
    mx = std::max(mx, std::abs(C.val[i]));
  if (mx > 0)
    C *= 1.0 / mx;
  // The ellipse parameters come from the well-conditioned normalised conic (pixel conics of
  // thin ellipses lose the determinant to cancellation), mapped to pixels by the affine K.
  ProjectedEllipse e;
  const ProjectedEllipse en = ellipseFromConic(Cn);
  if (en.valid) {
    const double ca = std::cos(en.angle_deg * CV_PI / 180), sa = std::sin(en.angle_deg * CV_PI / 180);
    // Semi-axis vectors in normalised coordinates, scaled by (fx, fy).
    const cv::Vec2d ax(cam.fx * en.a * ca, cam.fy * en.a * sa), bx(-cam.fx * en.b * sa, cam.fy * en.b * ca);
    // The image of the unit circle under [ax bx]: its axes are the singular vectors.
    const cv::Matx22d Mt(ax[0], bx[0], ax[1], bx[1]);
    cv::Matx22d S = Mt * Mt.t();  // = a'^2 u u^T + b'^2 v v^T
    const double tr = S(0, 0) + S(1, 1);
    const double disc = std::sqrt(std::max(0.0, 0.25 * (S(0, 0) - S(1, 1)) * (S(0, 0) - S(1, 1)) +
                                                    S(0, 1) * S(0, 1)));
    const double l1 = 0.5 * tr + disc, l2 = std::max(0.0, 0.5 * tr - disc);
    double vx = S(0, 1), vy = l1 - S(0, 0);
    const double wx = l1 - S(1, 1), wy = S(0, 1);
    if (std::hypot(wx, wy) > std::hypot(vx, vy)) {
      vx = wx;
      vy = wy;
    }
    if (std::hypot(vx, vy) == 0) {
      vx = 1;
      vy = 0;
    }
    double ang = std::atan2(vy, vx) * 180.0 / CV_PI;
    if (ang < 0)
      ang += 180.0;
    if (ang >= 180.0)
      ang -= 180.0;
    e.cx = cam.fx * en.cx + cam.cx + 0.5;
    e.cy = cam.fy * en.cy + cam.cy + 0.5;
    e.a = std::sqrt(l1);
    e.b = std::sqrt(l2);
    e.angle_deg = ang;
    e.valid = std::isfinite(e.a) && std::isfinite(e.b) && e.a > 0;
  }
  // The image is an ellipse only if every point of the circle is in front of the camera.
  const double zmin = c(2) - r * std::sqrt(std::max(0.0, 1.0 - n(2) * n(2)));
  if (!(zmin > 1e-6))
    e.valid = false;
  e.conic = C;
  return e;
}

double conicDistance(const cv::Matx33d &C, double u, double v) {
  const double q = conicValue(C, u, v);
  const double gx = 2 * (C(0, 0) * u + C(0, 1) * v + C(0, 2));
  const double gy = 2 * (C(0, 1) * u + C(1, 1) * v + C(1, 2));
  const double g = std::hypot(gx, gy);
  return g > 0 ? std::abs(q) / g : 1e9;
}

} // namespace sf::synth
