// Step 6 of ringdetect: the 3-D circle(s) of known radius whose image is a given ellipse.
// Closed form (Safaee-Rad et al. 1992; Chen, Wu & Wada 2004): the ellipse and the camera centre
// span an oblique elliptic cone; in its eigen frame (l1 >= l2 > 0 > l3) the planes that cut it
// in a circle have normals (+-sqrt((l1-l2)/(l1-l3)), 0, sqrt((l2-l3)/(l1-l3))), and the known
// radius fixes the distance. Both solutions are returned; the centre is the true 3-D centre, so
// its projection is the projected circle centre, free of the perspective bias of the ellipse
// centre.
#pragma once

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "ring/ellipse.h"

namespace sf {
namespace ring {

struct CirclePose {
  cv::Vec3d center; // mm, camera frame
  cv::Vec3d normal; // unit; sign convention: pointing away from the camera (normal . center > 0)
};

// e: ellipse in undistorted, edge-based pixel coordinates of cam. Returns the number of
// solutions (0 or 2).
int circlePosesFromEllipse(const Ellipse &e, const CameraModel &cam, double radius,
                           CirclePose out[2]);

// Image (undistorted, edge-based px) of the 3-D circle; false if it is not an ellipse (the
// circle crosses the plane z = 0 or is seen exactly edge-on).
bool projectCircle(const CameraModel &cam, const cv::Vec3d &center, const cv::Vec3d &normal,
                   double radius, Ellipse &out);

// Undistorted, edge-based pixel of a camera-frame point (no distortion applied).
cv::Point2d projectUndistorted(const CameraModel &cam, const cv::Vec3d &p);

// Angle between two unit vectors, ignoring their sign (degrees, 0..90).
double axisAngleDeg(const cv::Vec3d &a, const cv::Vec3d &b);

} // namespace ring
} // namespace sf
