#include "fusion/backbone_spline.h"

#include <algorithm>
#include <cmath>

namespace sf {
namespace fusion {

void sampleBackbone(const std::vector<Eigen::Vector3d> &p, int per_segment,
                    std::vector<Eigen::Vector3d> *out) {
  out->clear();
  const int n = int(p.size());
  if (n < 2 || per_segment < 1)
    return;
  for (int i = 0; i + 1 < n; ++i) {
    /* phantom end points by quadratic extrapolation (straight with only two points), so the
     * end segments keep the curvature of their neighbours */
    const Eigen::Vector3d p1 = p[i], p2 = p[i + 1];
    const Eigen::Vector3d p0 = i > 0    ? p[i - 1]
                               : n >= 3 ? Eigen::Vector3d(3 * p[0] - 3 * p[1] + p[2])
                                        : Eigen::Vector3d(2 * p1 - p2);
    const Eigen::Vector3d p3 = i + 2 < n ? p[i + 2]
                               : n >= 3  ? Eigen::Vector3d(3 * p[n - 1] - 3 * p[n - 2] + p[n - 3])
                                         : Eigen::Vector3d(2 * p2 - p1);
    auto knot = [](double t, const Eigen::Vector3d &a, const Eigen::Vector3d &b) {
      return t + std::max(1e-9, std::sqrt((b - a).norm())); /* centripetal: alpha = 0.5 */
    };
    const double t0 = 0, t1 = knot(t0, p0, p1), t2 = knot(t1, p1, p2), t3 = knot(t2, p2, p3);
    for (int k = 0; k < per_segment; ++k) {
      const double t = t1 + (t2 - t1) * k / per_segment;
      const Eigen::Vector3d a1 = (t1 - t) / (t1 - t0) * p0 + (t - t0) / (t1 - t0) * p1;
      const Eigen::Vector3d a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2;
      const Eigen::Vector3d a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3;
      const Eigen::Vector3d b1 = (t2 - t) / (t2 - t0) * a1 + (t - t0) / (t2 - t0) * a2;
      const Eigen::Vector3d b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3;
      out->push_back((t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2);
    }
  }
  out->push_back(p.back());
}

static double segDist(const Eigen::Vector3d &p, const Eigen::Vector3d &a, const Eigen::Vector3d &b,
                      double *s) {
  const Eigen::Vector3d ab = b - a;
  const double l2 = ab.squaredNorm();
  *s = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (a + *s * ab - p).norm();
}

double distanceToPolyline(const Eigen::Vector3d &p, const std::vector<Eigen::Vector3d> &line) {
  if (line.empty())
    return -1;
  if (line.size() == 1)
    return (p - line[0]).norm();
  double best = 1e300, s;
  for (size_t i = 0; i + 1 < line.size(); ++i)
    best = std::min(best, segDist(p, line[i], line[i + 1], &s));
  return best;
}

int centerlineAgreement(const std::vector<Eigen::Vector3d> &cl,
                        const std::vector<Eigen::Vector3d> &bb, double *rms, double *mx) {
  *rms = *mx = -1;
  if (bb.size() < 2)
    return 0;
  double acc = 0, worst = 0;
  int used = 0;
  for (const auto &p : cl) {
    if (!p.allFinite())
      continue;
    double best = 1e300, s_best = 0;
    size_t i_best = 0;
    for (size_t i = 0; i + 1 < bb.size(); ++i) {
      double s;
      const double d = segDist(p, bb[i], bb[i + 1], &s);
      if (d < best) {
        best = d;
        s_best = s;
        i_best = i;
      }
    }
    const bool at_start = i_best == 0 && s_best <= 0.0;
    const bool at_end = i_best + 2 == bb.size() && s_best >= 1.0;
    if (at_start || at_end)
      continue;
    acc += best * best;
    worst = std::max(worst, best);
    ++used;
  }
  if (used) {
    *rms = std::sqrt(acc / used);
    *mx = worst;
  }
  return used;
}

} // namespace fusion
} // namespace sf
