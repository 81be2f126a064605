// From patch scores to the arm's geometry: spatial consistency (smoothing, largest region),
// centre line (smoothed medial curve), diameter perpendicular to it refined on image edges,
// distance from the known real diameter, the 3-D centre line, and the plausibility check
// against ring markers. All pixel coordinates are edge-based (pixel (0,0) centre = (0.5,0.5)).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "common/camera_model.h"
#include "svm/arm_branches.h"
#include "svm/patch_features.h"

namespace sf {

// Lab-mean distance (features' 0..1 scale) below which an instrument branch and the arm are
// taken to be indistinguishable in colour (then no occluder cells are marked).
constexpr double kMinOccluderSeparation = 0.1;

struct ArmGeometryConfig {
  int n_points = 24;               // centre-line samples
  double smoothing = 0.8;          // Gaussian sigma of the score smoothing (patches, 0 = off)
  int min_region_patches = 4;      // smaller regions are not an arm
  double diameter_mm = 14;         // real arm diameter
  bool refine_edges = true;        // sub-patch edge refinement on the image
  double max_fill_fraction = 0.85; // region larger than this share of the grid: no centre line
  // A region with ring-band patches (see estimate's @ring_band) outweighs a region up to this
  // many times larger without: the arm carries its green ring markers, an instrument shaft or
  // a highlight that the classifier takes for arm does not.
  double ring_region_weight = 4;
  // Split instrument branches off the kept region (src/svm/arm_branches.h): the pair of region
  // ends whose path crosses the most ring bands is the arm.
  bool split_branches = true;
};

struct ArmGeometry {
  bool found = false;          // a region large enough was found
  cv::Mat region;              // CV_8U grid (rows x cols), 1 = arm region kept
  cv::Mat occluded;            // CV_8U grid or empty: 1 = cells where an occluder covers the arm
  std::vector<float> smoothed; // smoothed scores (grid order)
  int region_patches = 0;
  // Centre line (may be empty when the region fills the frame)
  std::vector<cv::Point2d> centerline;  // px
  std::vector<double> diameter_px;      // perpendicular apparent diameter per sample
  std::vector<cv::Point2d> left, right; // edge points per sample (px)
  std::vector<unsigned char> measured;  // 1 = both edges found inside the image
  std::vector<unsigned char> refined;   // 1 = edges refined on the image
  // Dense outline (edges every half patch along the centre line; the output samples are a
  // subset): the mask is drawn from it.
  std::vector<cv::Point2d> outline_left, outline_right;
  bool has_3d = false;
  std::vector<cv::Point3d> centerline_3d; // mm, camera frame
  double distance_mm = 0;                 // mean depth (z) of the centre line
  double confidence = 0;
};

class ArmGeometryEstimator {
public:
  // @image (same layout as given to the features) is used for edge refinement; @camera may be
  // invalid (then no 3-D). @ring_band (optional, grid order): 1 where a patch shows ring-band
  // colour, used to choose between candidate regions and branches. @colour (optional, one row
  // per patch, CIE Lab means in columns 0..2, e.g. the patch features): finds where a removed
  // instrument branch continues over the arm (ArmGeometry::occluded).
  void estimate(const std::vector<float> &scores, const PatchGrid &grid, const cv::Mat &image,
                const PixelLayout &layout, const CameraModel &camera, const ArmGeometryConfig &cfg,
                ArmGeometry &out, const std::vector<unsigned char> *ring_band = nullptr,
                const cv::Mat *colour = nullptr);

private:
  cv::Mat score_, smooth_, bin_, labels_, stats_, cents_, full_region_;
  ArmBranchSplitter splitter_;
  std::vector<std::pair<float, int>> heap_; // geodesic queue, reused
  std::vector<float> dist_;
  std::vector<int> ring_count_;
};

// Full-resolution mask of the detected arm (edge polygon between the centre-line samples and
// round end caps); the region's patches when there is no centre line.
cv::Mat armMask(const ArmGeometry &g, const PatchGrid &grid, cv::Size size);

struct RingObservation {
  cv::Point2d center_px; // centre of the ring's image (px)
  bool has_depth = false;
  double depth_mm = 0; // z of the ring centre in the camera frame
};

// Agreement of rings with the arm: each ring should lie on the centre line (Gaussian score with
// sigma = half the local apparent radius) and, when both have depth, at the same depth (sigma =
// 5 % of the depth). Returns 0..1, the mean over rings, or -1 when there is nothing to check.
double armRingPlausibility(const ArmGeometry &g, const std::vector<RingObservation> &rings);

} // namespace sf
