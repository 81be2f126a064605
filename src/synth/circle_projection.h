// Exact perspective projection of a 3-D circle: the image of a circle is the conic where the
// cone through the camera centre and the circle meets the image plane (no pixel fitting).
#pragma once

#include <opencv2/core.hpp>

#include "common/camera_model.h"

namespace sf::synth {

struct ProjectedEllipse {
  bool valid = false;    // false when the circle is not entirely in front of the camera
  double cx = 0, cy = 0; // centre (edge-based pixels: centre of pixel (0,0) is (0.5, 0.5))
  double a = 0, b = 0;   // semi-axes (px), a >= b
  double angle_deg = 0;  // major axis from +x towards +y, in [0, 180)
  // Conic in edge-based undistorted pixel coordinates p = (u, v, 1): p^T C p = 0 on the image
  // of the circle, p^T C p < 0 for rays that pass through the circle's disc.
  cv::Matx33d conic;
};

// Circle with centre c, unit normal n and radius r, camera frame (mm). Uses the pinhole part of
// cam (fx, fy, cx, cy); with lens distortion the result is the undistorted-image conic.
ProjectedEllipse projectCircle(const cv::Vec3d &c, const cv::Vec3d &n, double r,
                               const CameraModel &cam);

// The conic in normalised camera coordinates m = (x/z, y/z, 1) (same sign convention).
cv::Matx33d circleConicNormalised(const cv::Vec3d &c, const cv::Vec3d &n, double r);

// Ellipse parameters of a conic in pixel coordinates (valid = false if it is not an ellipse).
ProjectedEllipse ellipseFromConic(const cv::Matx33d &C);

// First-order geometric distance (px) of pixel point (u, v) to the conic: |Q| / |grad Q|.
double conicDistance(const cv::Matx33d &C, double u, double v);
// Value of the conic form at (u, v).
inline double conicValue(const cv::Matx33d &C, double u, double v) {
  return C(0, 0) * u * u + 2 * C(0, 1) * u * v + C(1, 1) * v * v + 2 * C(0, 2) * u +
         2 * C(1, 2) * v + C(2, 2);
}

} // namespace sf::synth
