// Step 4b of ringdetect: sub-pixel edge points of the band. Instead of integer contour pixels,
// points are sampled along a coarse ellipse at about one per pixel of arc; each is moved along
// the local gradient of the (slightly smoothed) greenness image to where the profile crosses the
// level halfway between the band and the background next to it. With calibration the search
// runs in the raw (distorted) image and the found points are undistorted, so the fit sees
// undistorted coordinates while the image is never remapped.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "ring/ellipse.h"

namespace sf {
namespace ring {

struct EdgeSearchParams {
  double half_window = 3.0;     // px searched on each side of the predicted point
  double step = 0.25;           // px between profile samples
  double spacing = 1.0;         // px of arc between edge points
  double min_contrast = 15.0;   // greenness units (2G-R-B) between band and background
  double min_band_level = 20.0; // the band side must be this green (rejects the arm's silhouette)
};

// Bilinear sample of a CV_32F image at continuous, edge-based coordinates (x, y) relative to
// the image's top-left corner; clamped at the border.
float sampleBilinear(const cv::Mat &img, double x, double y);

// G: greenness (CV_32F) of the frame region whose top-left pixel is frame pixel `origin`.
// e: ellipse in undistorted edge-based frame pixels (or raw pixels when cam is null or has no
// distortion). Phases phi0 -> phi1 (phi1 > phi0) are sampled. Appends to out (undistorted
// coordinates) and to out_phase (the ellipse phase each search started from). Returns the number
// of points found. inside_votes (optional) counts the points where the band was on the inner
// side of the ellipse.
int subpixelEdgesAlongEllipse(const cv::Mat &G, cv::Point origin, const Ellipse &e, double phi0,
                              double phi1, const CameraModel *cam, const EdgeSearchParams &p,
                              std::vector<cv::Point2d> &out,
                              std::vector<double> *out_phase = nullptr,
                              int *inside_votes = nullptr);

// Undistorts edge-based pixels (in place) with enough iterations for strong endoscope barrel
// distortion (cv::undistortPoints stops after 5, which leaves ~0.1 px at the corners).
void undistortEdgePixels(const CameraModel &cam, std::vector<cv::Point2d> &pts);

// Moves one point along direction dir (unit, pointing from the background into the band) to the
// mid-level crossing. Returns false when no crossing with enough contrast is found.
bool refineEdgePoint(const cv::Mat &G, cv::Point2d p_local, cv::Point2d dir,
                     const EdgeSearchParams &p, cv::Point2d &out_local);

} // namespace ring
} // namespace sf
