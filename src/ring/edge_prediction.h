// Temporal start of an edge fit: the edge ellipses of the rings found in the previous frame,
// moved onto this frame's contour points. On video a band moves a few pixels between frames, so
// last frame's sub-pixel ellipse, shifted by the motion, is a better start for the sub-pixel
// edge search than a RANSAC fit to this frame's coarse (half-resolution) contour: the detector
// then skips RANSAC and the first of its two sub-pixel passes (ring_detector.cpp, fitEdge).
// Only a translation is estimated: between frames the shape changes by far less than the
// search window, and a free scale could slide a near-frontal band's inner-edge prediction onto
// its outer edge, a few px away.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "ring/ellipse.h"

namespace sf {
namespace ring {

struct EdgePredictionParams {
  double max_shift_px = 12.0;    // motion between frames searched for (px)
  double inlier_px = 1.5;        // |Sampson distance| of a contour point that fits (px)
  double min_inlier_ratio = 0.7; // of the contour points, for the prediction to be taken
  // The best prediction must beat every other one clearly (the two edges of a near-frontal band
  // are only a few px apart): the runner-up may have at most this fraction of its inliers.
  double max_runner_up_ratio = 0.5;
};

struct EdgePrediction {
  int index = -1;  // of the chosen predicted ellipse, -1: none taken
  Ellipse ellipse; // the prediction moved by `shift`
  cv::Point2d shift{0, 0};
  double inlier_ratio = 0;
};

// Robust least-squares translation d of ellipse e onto pts (minimises the Sampson distances of
// pts - d to e; Tukey weights with a cut that shrinks from max_shift to inlier_px). Returns the
// inlier ratio at the end; d is the shift.
double alignEllipseShift(const Ellipse &e, const std::vector<cv::Point2d> &pts,
                         const EdgePredictionParams &p, cv::Point2d &d);

// The predicted ellipse (of `predicted`) that explains pts after a shift, if one does so clearly
// (see EdgePredictionParams). Only predictions whose box, grown by max_shift, meets the points'
// box are tried.
bool predictEdge(const std::vector<Ellipse> &predicted, const std::vector<cv::Point2d> &pts,
                 const EdgePredictionParams &p, EdgePrediction &out);

} // namespace ring
} // namespace sf
