/* 8-connected regions of a sparse binary mask by flood fill from its set pixels only. The masks
 * here (the white-object and Shen & Cai highlight grids, one sample per 8x8 pixels) are mostly
 * empty, and cv::connectedComponentsWithStats costs about 0.17 ms on a 240x135 grid whatever
 * its content (a tenth of a 1080p frame's budget); this costs one scan of the mask plus work
 * proportional to the set pixels. The regions, boxes and areas are OpenCV's (tested); labels are
 * numbered in raster order of each region's first pixel (OpenCV's block-based scan may number
 * them otherwise, which only matters for ties in the callers' "largest region"). Masks with more
 * than 1/16 of their pixels set go to OpenCV's labelling, which is faster there. */
#pragma once

#include <opencv2/core.hpp>

#include <vector>

namespace sf {
namespace specular {

class SparseComponents {
public:
  struct Region {
    int left, top, right, bottom; /* inclusive bounds */
    int area;
    cv::Rect box() const { return {left, top, right - left + 1, bottom - top + 1}; }
  };
  /* Labels the non-zero pixels of @mask (CV_8UC1): labels() gets 0 for the background and
   * 1..n for the regions; returns n. */
  int label(const cv::Mat &mask);
  const cv::Mat &labels() const { return labels_; }
  /* Region i (1..n). */
  const Region &region(int i) const { return regions_[i - 1]; }

private:
  cv::Mat labels_;            /* CV_32S */
  cv::Mat stats_, centroids_; /* dense masks: OpenCV's labelling */
  std::vector<Region> regions_;
  std::vector<int> stack_;
};

} // namespace specular
} // namespace sf
