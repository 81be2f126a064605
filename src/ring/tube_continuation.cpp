#include "ring/tube_continuation.h"

#include "ring/green_mask.h"

#include <algorithm>
#include <cmath>

namespace sf {
namespace ring {

namespace {

// Mean chromaticity (r, g) of a 3x3 patch around px; false outside the image, too dark, or
// green (a band, not the tube).
bool chromaAt(const ImageView &img, const cv::Point2d &px, int min_value, cv::Point2d &rg) {
  const int x0 = static_cast<int>(std::floor(px.x)) - 1,
            y0 = static_cast<int>(std::floor(px.y)) - 1;
  if (x0 < 0 || y0 < 0 || x0 + 3 > img.width || y0 + 3 > img.height)
    return false;
  int sr = 0, sg = 0, sb = 0;
  for (int y = y0; y < y0 + 3; ++y)
    for (int x = x0; x < x0 + 3; ++x) {
      int r, g, b;
      pixelRgb(img, x, y, r, g, b);
      sr += r;
      sg += g;
      sb += b;
    }
  const int sum = sr + sg + sb;
  if (sum < 27 * min_value || (sg > sr && sg > sb))
    return false;
  rg = {static_cast<double>(sr) / sum, static_cast<double>(sg) / sum};
  return true;
}

} // namespace

TubeBeyond tubeBeyond(const ImageView &img, const CameraModel &cam, const cv::Vec3d &center,
                      const cv::Vec3d &axis, double ring_diameter, double band_width,
                      const TubeProbeParams &p) {
  if (!img.valid() || !cam.valid || center[2] <= 0 || p.samples < 2)
    return TubeBeyond::Unknown;
  const cv::Vec3d n = cv::normalize(axis);
  const cv::Point2d c = cam.project(cv::Point3d(center));
  // The ring's image radius, from a point on the ring perpendicular to the axis and to the ray.
  cv::Vec3d side = n.cross(center);
  if (cv::norm(side) < 1e-9)
    return TubeBeyond::Unknown;
  side = cv::normalize(side);
  const double radius_px =
      cv::norm(cam.project(cv::Point3d(center + 0.5 * ring_diameter * side)) - c);

  const double R = 0.5 * ring_diameter;
  const double cos_beta = std::abs(n.dot(cv::normalize(center)));
  const double sin_beta = std::sqrt(std::max(0.0, 1 - cos_beta * cos_beta));
  if (cos_beta > p.max_cot_beta * sin_beta)
    return TubeBeyond::Unknown;
  const double hidden = R * cos_beta / sin_beta;

  // Reference: the tube on the chain side of the band.
  cv::Point2d ref(0, 0);
  int nref = 0;
  for (int k = 0; k < p.samples; ++k) {
    const double t =
        0.5 * band_width + hidden +
        R * (p.reference_from + (p.reference_to - p.reference_from) * k / (p.samples - 1));
    const cv::Vec3d q = center - t * n;
    if (q[2] <= 0)
      continue;
    cv::Point2d rg;
    if (chromaAt(img, cam.project(cv::Point3d(q)), p.min_value, rg)) {
      ref += rg;
      ++nref;
    }
  }
  if (nref < (p.samples + 1) / 2)
    return TubeBeyond::Unknown;
  ref *= 1.0 / nref;

  int usable = 0, same = 0;
  for (int k = 0; k < p.samples; ++k) {
    const double t =
        hidden + R * (p.probe_from + (p.probe_to - p.probe_from) * k / (p.samples - 1));
    const cv::Vec3d q = center + t * n;
    if (q[2] <= 0)
      return TubeBeyond::Unknown;
    const cv::Point2d px = cam.project(cv::Point3d(q));
    if (cv::norm(px - c) < p.min_image_offset_radii * radius_px)
      return TubeBeyond::Unknown; // the continuation projects onto the ring itself // the axis
                                  // points nearly along the view ray
    cv::Point2d rg;
    if (!chromaAt(img, px, p.min_value, rg))
      continue;
    ++usable;
    same += cv::norm(rg - ref) <= p.max_chroma_distance;
  }
  if (usable < (p.samples + 1) / 2)
    return TubeBeyond::Unknown;
  if (same >= p.min_fraction * usable)
    return TubeBeyond::Continues;
  if (usable - same >= p.min_fraction * usable)
    return TubeBeyond::Ends;
  return TubeBeyond::Unknown;
}

} // namespace ring
} // namespace sf
