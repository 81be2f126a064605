// Centripetal Catmull-Rom curves through ordered points (no overshoot, no cusps) for drawing the
// backbone through ring centres in 2-D and 3-D: the same curve as fusion::sampleBackbone.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace sf {

// Samples a centripetal Catmull-Rom spline through @pts with @per_segment samples per span.
// Returns @pts unchanged when there are fewer than 3 points.
std::vector<cv::Point2d> catmullRom(const std::vector<cv::Point2d> &pts, int per_segment = 16);
std::vector<cv::Point3d> catmullRom(const std::vector<cv::Point3d> &pts, int per_segment = 16);

} // namespace sf
