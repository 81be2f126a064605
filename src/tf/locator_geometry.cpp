#include "tf/locator_geometry.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace sf {
namespace tf {

static std::string fmt(const char *f, double a, double b = 0, double c = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

double segmentDistance(const Eigen::Vector3d &p1, const Eigen::Vector3d &q1,
                       const Eigen::Vector3d &p2, const Eigen::Vector3d &q2) {
  /* Closest points of two segments (clamped parameters), the classic construction. */
  const Eigen::Vector3d d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0, t = 0;
  if (a <= 1e-12 && e <= 1e-12)
    return r.norm();
  if (a <= 1e-12) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= 1e-12) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > 1e-12 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p1 + s * d1) - (p2 + t * d2)).norm();
}

std::vector<LocatorIssue> checkLocatorGeometry(const LocatorDefinition &loc) {
  std::vector<LocatorIssue> out;
  const std::string who = "locator \"" + loc.name + "\": ";
  const int n = int(loc.markers.size());
  const double d = loc.marker_diameter_mm;
  for (const auto &m : loc.markers)
    if (!m.allFinite()) {
      out.push_back({true, who + "a marker position is not a finite number"});
      return out;
    }
  if (n < kLocatorMinMarkers)
    out.push_back({true, who + fmt("%.0f markers; at least 3 are needed", n)});
  else if (n < kLocatorRecommendedMarkers)
    out.push_back({false, who + "3 markers; 4 or more are recommended"});
  if (!(d >= kMarkerMinDiameterMm && d <= kMarkerMaxDiameterMm))
    out.push_back({false, who + fmt("marker diameter %.1f mm is outside the 10-12 mm range "
                                    "(10 mm recommended)",
                                    d)});
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const double dist = (loc.markers[i] - loc.markers[j]).norm();
      if (dist < 2 * kMarkerMinDiameterMm)
        out.push_back({true, who + fmt("markers %.0f and %.0f are %.1f mm apart; the minimum "
                                       "is twice the minimum marker diameter (20 mm)",
                                       i, j, dist)});
      else if (dist < 2 * d)
        out.push_back({false, who + fmt("markers %.0f and %.0f are closer than twice the "
                                        "marker diameter (%.1f mm)",
                                        i, j, dist)});
    }
  /* Segments between markers, against every other segment that shares no marker. */
  std::vector<std::pair<int, int>> segs;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      segs.push_back({a, b});
  for (size_t s1 = 0; s1 < segs.size(); ++s1)
    for (size_t s2 = s1 + 1; s2 < segs.size(); ++s2) {
      const auto [a, b] = segs[s1];
      const auto [c, e] = segs[s2];
      if (a == c || a == e || b == c || b == e)
        continue;
      const double sd =
          segmentDistance(loc.markers[a], loc.markers[b], loc.markers[c], loc.markers[e]);
      char buf[200];
      std::snprintf(buf, sizeof buf, "segments %d-%d and %d-%d are %.1f mm apart", a, b, c, e, sd);
      if (sd <= kMarkerMinDiameterMm)
        out.push_back({true, who + buf +
                                 "; they must be further apart than the minimum "
                                 "marker diameter (10 mm)"});
      else if (sd <= d)
        out.push_back({false, who + buf + "; recommended: further than the marker diameter"});
    }
  if (n >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto &m : loc.markers)
      mean += m / n;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto &m : loc.markers)
      cov += (m - mean) * (m - mean).transpose() / n;
    /* Eigenvalues (ascending) are mean squared distances along the principal axes: the RMS
     * distance from the best plane is sqrt(l0), from the best line sqrt(l0 + l1). */
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    const Eigen::Vector3d l = es.eigenvalues().cwiseMax(0.0);
    const double off_line = std::sqrt(l[0] + l[1]);
    const double off_plane = std::sqrt(l[0]);
    if (off_line < kLocatorFlatnessMm)
      out.push_back({true, who + "the markers lie on a straight line; the pose is undefined"});
    else if (off_plane < kLocatorFlatnessMm)
      out.push_back({false, who + "the markers lie in one plane; spreading them in x, y and z "
                                  "is recommended"});
  }
  return out;
}

} // namespace tf
} // namespace sf
