#include "overlay/spline.h"

#include <cmath>

namespace sf {

namespace {

template <typename P> double dist(const P &a, const P &b) {
  return std::sqrt((a - b).dot(a - b));
}

// Barry-Goldman pyramid for one span P1..P2 of a centripetal (alpha = 0.5) Catmull-Rom curve.
template <typename P> std::vector<P> sample(const std::vector<P> &in, int per) {
  if (in.size() < 3 || per < 1)
    return in;
  std::vector<P> pts;
  pts.reserve(in.size() + 2);
  pts.push_back(in[0] * 2.0 - in[1]); // mirrored end points keep the ends natural
  pts.insert(pts.end(), in.begin(), in.end());
  pts.push_back(in.back() * 2.0 - in[in.size() - 2]);
  std::vector<P> out;
  out.reserve((in.size() - 1) * per + 1);
  for (size_t i = 1; i + 2 < pts.size(); ++i) {
    const P &p0 = pts[i - 1], &p1 = pts[i], &p2 = pts[i + 1], &p3 = pts[i + 2];
    const double t0 = 0, t1 = t0 + std::max(1e-9, std::sqrt(dist(p0, p1)));
    const double t2 = t1 + std::max(1e-9, std::sqrt(dist(p1, p2)));
    const double t3 = t2 + std::max(1e-9, std::sqrt(dist(p2, p3)));
    for (int k = 0; k < per; ++k) {
      const double t = t1 + (t2 - t1) * k / per;
      const P a1 = p0 * ((t1 - t) / (t1 - t0)) + p1 * ((t - t0) / (t1 - t0));
      const P a2 = p1 * ((t2 - t) / (t2 - t1)) + p2 * ((t - t1) / (t2 - t1));
      const P a3 = p2 * ((t3 - t) / (t3 - t2)) + p3 * ((t - t2) / (t3 - t2));
      const P b1 = a1 * ((t2 - t) / (t2 - t0)) + a2 * ((t - t0) / (t2 - t0));
      const P b2 = a2 * ((t3 - t) / (t3 - t1)) + a3 * ((t - t1) / (t3 - t1));
      out.push_back(b1 * ((t2 - t) / (t2 - t1)) + b2 * ((t - t1) / (t2 - t1)));
    }
  }
  out.push_back(in.back());
  return out;
}

} // namespace

std::vector<cv::Point2d> catmullRom(const std::vector<cv::Point2d> &pts, int per_segment) {
  return sample(pts, per_segment);
}

std::vector<cv::Point3d> catmullRom(const std::vector<cv::Point3d> &pts, int per_segment) {
  return sample(pts, per_segment);
}

} // namespace sf
