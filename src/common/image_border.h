/* Distance along a ray to the image border, shared by the ring numbering (which end of a chain
 * points at a border) and the arm geometry (how far a centre line may be extended). */
#pragma once

#include <algorithm>

#include <opencv2/core/types.hpp>

namespace sf {

/* Distance from p (inside a w x h image, edge-based pixel coordinates) along the unit direction
 * d to the image border; 0 when p is on or outside it. */
inline double distanceToImageBorder(const cv::Point2d &p, const cv::Point2d &d, int w, int h) {
  double t = 1e18;
  if (d.x > 1e-12)
    t = std::min(t, (w - p.x) / d.x);
  if (d.x < -1e-12)
    t = std::min(t, -p.x / d.x);
  if (d.y > 1e-12)
    t = std::min(t, (h - p.y) / d.y);
  if (d.y < -1e-12)
    t = std::min(t, -p.y / d.y);
  return std::max(0.0, t);
}

} // namespace sf
