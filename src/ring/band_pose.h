// Step 6b of ringdetect: one pose per ring band from its edge circles, and the choice between
// the two solutions of the circle-pose ambiguity.
//  - Two edges: the band's edges are parallel circles of the same diameter, band-width apart.
//    Of the 2 x 2 combinations of their solutions the one whose normals agree and whose centres
//    are band-width apart along the normal wins when it beats the runner-up by a margin.
//  - Otherwise the caller resolves it with the previous frame (chooseByPrior) or with the
//    neighbouring rings (chooseByChord: the chord to a neighbour ring on a gently bending arm is
//    close to the ring normal).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "ring/circle_pose.h"

namespace sf {
namespace ring {

enum class AmbiguityCue { None = 0, BandEdges, PreviousFrame, Neighbours, Single };

struct BandPose {
  bool ok = false;
  cv::Vec3d center, normal;         // band mid-plane circle (mm, camera frame), chosen solution
  cv::Vec3d alt_center, alt_normal; // the other solution
  double edge_offset[2] = {0, 0};   // signed position of each edge along the normal (mm)
  double margin_deg = 0;            // how much better the chosen combination fitted (deg)
  double consistency_deg = 0;       // disagreement of the chosen combination (deg-equivalent)
  AmbiguityCue cue = AmbiguityCue::None;
};

// Two-edge band. Score of a combination = angle between the normals (deg) + 30 * |spacing -
// band_width| / band_width. Returns false when no combination is consistent within max_score.
bool bandPoseFromEdges(const CirclePose a[2], const CirclePose b[2], double band_width,
                       double max_score, double min_margin_deg, BandPose &out);

// One-edge band: the mid-plane circle is half a band width from the edge, on the band's side
// (side_sign = +1: along the normal as returned by circlePosesFromEllipse).
void bandPoseFromOneEdge(const CirclePose e[2], double band_width, const int side_sign[2],
                         BandPose &out);

// Swaps to the alternative solution when it is closer to the prior normal (sign ignored).
void chooseByPrior(BandPose &p, const cv::Vec3d &prior_normal, AmbiguityCue cue);

// Swaps to the alternative solution when its normal is closer to the chord direction.
void chooseByChord(BandPose &p, const cv::Vec3d &chord);

} // namespace ring
} // namespace sf
