#include "ring/edge_prediction.h"

#include <algorithm>
#include <cmath>

namespace sf {
namespace ring {

double alignEllipseShift(const Ellipse &e, const std::vector<cv::Point2d> &pts,
                         const EdgePredictionParams &p, cv::Point2d &d) {
  d = {0, 0};
  if (pts.empty() || !e.valid())
    return 0;
  const Conic q = e.conic();
  // The cut shrinks over the iterations so that a start off by several px is pulled in by all
  // points first and then settles on the points of this edge only.
  const double cuts[] = {p.max_shift_px, 0.5 * p.max_shift_px, 4 * p.inlier_px, 2 * p.inlier_px,
                         2 * p.inlier_px};
  for (double cut : cuts) {
    double a11 = 0, a12 = 0, a22 = 0, b1 = 0, b2 = 0;
    for (const cv::Point2d &pt : pts) {
      const double x = pt.x - d.x, y = pt.y - d.y;
      const double v = q[0] * x * x + q[1] * x * y + q[2] * y * y + q[3] * x + q[4] * y + q[5];
      const double gx = 2 * q[0] * x + q[1] * y + q[3], gy = q[1] * x + 2 * q[2] * y + q[4];
      const double gn = std::sqrt(gx * gx + gy * gy);
      if (!(gn > 0))
        continue;
      const double r = v / gn, nx = gx / gn, ny = gy / gn;
      const double u = r / cut;
      if (std::abs(u) >= 1)
        continue;
      const double w = (1 - u * u) * (1 - u * u);
      // r(d + delta) ~ r - n . delta
      a11 += w * nx * nx;
      a12 += w * nx * ny;
      a22 += w * ny * ny;
      b1 += w * nx * r;
      b2 += w * ny * r;
    }
    const double det = a11 * a22 - a12 * a12;
    // A straight-ish arc does not fix the shift along itself: solve with a small ridge, so that
    // the shift stays put in that direction instead of running off.
    const double ridge = 1e-3 * (a11 + a22);
    const double A11 = a11 + ridge, A22 = a22 + ridge, dt = A11 * A22 - a12 * a12;
    if (!(det >= 0) || !(dt > 0))
      return 0;
    d.x += (A22 * b1 - a12 * b2) / dt;
    d.y += (A11 * b2 - a12 * b1) / dt;
    if (std::hypot(d.x, d.y) > p.max_shift_px)
      return 0;
  }
  int in = 0;
  for (const cv::Point2d &pt : pts)
    in += std::abs(sampsonDistance(q, pt.x - d.x, pt.y - d.y)) < p.inlier_px;
  return static_cast<double>(in) / pts.size();
}

bool predictEdge(const std::vector<Ellipse> &predicted, const std::vector<cv::Point2d> &pts,
                 const EdgePredictionParams &p, EdgePrediction &out) {
  out = EdgePrediction();
  if (pts.size() < 8 || predicted.empty())
    return false;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const cv::Point2d &pt : pts) {
    x0 = std::min(x0, pt.x);
    y0 = std::min(y0, pt.y);
    x1 = std::max(x1, pt.x);
    y1 = std::max(y1, pt.y);
  }
  double best = 0, second = 0;
  for (size_t i = 0; i < predicted.size(); ++i) {
    const Ellipse &e = predicted[i];
    if (!e.valid())
      continue;
    // The ellipse's box (its major semi-axis around the centre is a cheap, safe bound).
    const double g = e.a + p.max_shift_px;
    if (e.cx + g < x0 || e.cx - g > x1 || e.cy + g < y0 || e.cy - g > y1)
      continue;
    cv::Point2d d;
    const double ratio = alignEllipseShift(e, pts, p, d);
    if (ratio > best) {
      second = best;
      best = ratio;
      out.index = static_cast<int>(i);
      out.shift = d;
    } else if (ratio > second) {
      second = ratio;
    }
  }
  if (out.index < 0 || best < p.min_inlier_ratio || second > p.max_runner_up_ratio * best) {
    out.index = -1;
    return false;
  }
  out.ellipse = predicted[out.index];
  out.ellipse.cx += out.shift.x;
  out.ellipse.cy += out.shift.y;
  out.inlier_ratio = best;
  return true;
}

} // namespace ring
} // namespace sf
