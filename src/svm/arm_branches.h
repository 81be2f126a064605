// Splits the arm off a patch region that also holds an instrument shaft the classifier took for
// arm. The arm is one tube carrying ring bands; a shaft touching or crossing it makes the region
// a tree with more than two ends (a Y, T or X). The region's ends are found as the tips of its
// geodesic skeleton tree; the pair of ends whose geodesic path crosses the most ring bands
// (ties: the longer path) is the arm, and the branches off that path are removed.
#pragma once

#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace sf {

struct ArmBranchConfig {
  // A branch is an end at least this many tube diameters (geodesic) from the tree of the ends
  // found before it: shorter bumps (mixed patches, a cap) are part of the tube.
  double min_branch_diameters = 1.5;
  // Cells whose detour via them between the chosen ends exceeds this many diameters, and that
  // are connected to a rejected end through such cells, are removed.
  double cut_diameters = 0.5;
  int max_ends = 6;
};

struct ArmBranchResult {
  int ends = 0;               // ends of the region's skeleton tree (>= 2 when it has a path)
  int removed_cells = 0;      // cells removed with the rejected branches
  int rings_crossed = 0;      // ring-band clusters on the chosen path
  double diameter_cells = 0;  // tube diameter estimate (cells)
  int end_a = -1, end_b = -1; // chosen end cells (grid index)
};

// Cell-level geodesic distances (Dijkstra, 8-neighbours, diagonal sqrt 2) inside @mask
// (CV_8U rows x cols, nonzero = inside) from the @sources; unreachable cells get 1e30.
// @parent (optional): each cell's predecessor on its shortest path (-1 at sources).
// @heap (optional): scratch for the queue, reused between calls. @keep: @dist (and @parent)
// already hold distances to other sources; only improve them (adding sources to a set).
void cellGeodesic(const cv::Mat &mask, const std::vector<int> &sources, std::vector<float> &dist,
                  std::vector<int> *parent = nullptr,
                  std::vector<std::pair<float, int>> *heap = nullptr, bool keep = false);

// Cells of the kept arm region that continue a removed branch (an instrument crossing or
// touching the arm): kept cells whose mean colour (@colour: one row per grid cell, CIE Lab
// means in columns 0..2) is nearer the removed branch's mean than the arm's (the kept cells more
// than @diameter_cells from the branch), connected to the branch through such cells. Nothing
// when the two means are closer than @min_separation (colour cannot tell them apart). Writes
// @occluded (CV_8U 0/1) and returns its cell count.
int occluderCells(const cv::Mat &full_region, const cv::Mat &region, const cv::Mat &colour,
                  double diameter_cells, double min_separation, cv::Mat &occluded);

class ArmBranchSplitter {
public:
  // @region (CV_8U 0/1, one 8-connected region) is trimmed in place. @ring_band (grid order,
  // may be null): 1 where a patch shows ring-band colour.
  ArmBranchResult split(cv::Mat &region, const std::vector<unsigned char> *ring_band,
                        const ArmBranchConfig &cfg = {});

private:
  std::vector<float> tree_dist_;
  std::vector<std::vector<float>> end_dist_;
  std::vector<std::vector<int>> end_parent_;
  std::vector<int> parent_, stamp_, tree_;
  std::vector<std::pair<float, int>> heap_;
  cv::Mat dt_, padded_, ring_, ring_labels_, cut_, cut_labels_;
};

} // namespace sf
