// Steps 2 and 3 of ringdetect: contours of the green mask that look like (part of) a ring band,
// each split into the two edges of the band.
//
// Rules (all sizes in full-resolution pixels; a contour must pass every one):
//  1. area      : the region's area (outer minus holes) >= min_area;
//  2. size      : the longest side of its minimum-area rectangle lies in [min_size, max_size];
//  3. elongation: (long side of the minimum-area rectangle)^2 / area >= min_elongation: a disc
//                 gives 1.27, a square 1, a band seen from the side 4 or more, a piece of a band
//                 cut by a highlight about 2 (rejects blobs: a green instrument tip, speckle);
//  4. thickness : the mean thickness t = 2 * area / perimeter lies in [min_thickness,
//                 max_thickness] (rejects one-pixel lines and green fringes);
//  5. border    : regions that touch the frame border are kept (rings may leave the image).
// Each surviving region is split at its two tips into its convex (outer) and concave (inner)
// part; a region with a hole (a fully visible ring) gives its outer contour and its hole contour.
// Each part is one band edge, to be fitted as the visible arc of an ellipse.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace sf {
namespace ring {

struct BandRules {
  double min_area = 60.0;       // px^2
  double min_size = 16.0;       // px
  double max_size = 1800.0;     // px
  double min_elongation = 1.8;  // long^2 / area
  double min_thickness = 2.5;   // px
  double max_thickness = 200.0; // px
};

struct BandCandidate {
  std::vector<cv::Point2d> edge[2]; // full-resolution, edge-based pixel coordinates, contour order
  bool closed[2] = {false, false};  // the part is a whole closed contour (fully visible edge)
  bool convex[2] = {true, false};   // edge[k] came from the convex part of the region
  cv::Rect bbox;                    // full-resolution bounding box of the region
  double area = 0, length = 0, thickness = 0;
};

struct BandRejects {
  int area = 0, size = 0, elongation = 0, thickness = 0;
};

// mask: green mask at 1/step resolution whose pixel (i, j) samples frame pixel
// (offset.x + i*step, offset.y + j*step). Contours are traced on it (scratch is reused).
void findBandCandidates(const cv::Mat &mask, int step, cv::Point offset, const BandRules &rules,
                        std::vector<BandCandidate> &out, BandRejects *rejects = nullptr);

// Splits one closed contour (full-resolution points) at its tips (the two points farthest
// apart) into the convex (outer) run and the concave (inner) run. Points closer than
// max(trim_convex, trim_concave) px to either end of a run are left out: each run starts or ends
// with a short side of the band (the arm's silhouette or a highlight cut), which belongs to
// neither edge. Returns false when the contour is too short to split.
bool splitConvexConcave(const std::vector<cv::Point2d> &contour, double trim_convex,
                        double trim_concave, std::vector<cv::Point2d> &convex,
                        std::vector<cv::Point2d> &concave);

} // namespace ring
} // namespace sf
