/* Merges a long and a short exposure of the same scene into one frame: the pair analysis
 * (thumbnails, short-to-long intensity mapping, motion map), then one of the two methods.
 * Holds every buffer it needs, so repeated calls on same-size frames do not allocate. */
#pragma once

#include <opencv2/core.hpp>

#include "hdr/exposure_fusion.h"
#include "hdr/hsv_merge.h"
#include "hdr/pair_analysis.h"

namespace sf {
namespace hdr {

enum class Method { Hsv, Fusion };

struct MergeParams {
  Method method = Method::Fusion;
  /* Detect motion between the exposures and take moving areas from one exposure only. */
  bool deghost = true;
  PairAnalysisParams analysis;
  HsvMergeParams hsv;
  FusionParams fusion;
  /* hsv only: when the long frame is at most this much brighter than the short one (ratio of
   * 8-bit levels over well-exposed pixels), there is no extra range to gain and the long
   * frame is returned unchanged. */
  double hsv_min_level_ratio = 1.08;
};

struct MergeStats {
  double level_ratio = 1.0;     /* long/short ratio of 8-bit levels, well-exposed pixels */
  double motion_fraction = 0.0; /* fraction of thumbnail cells marked moving */
  double long_mean = 0.0, short_mean = 0.0;
  bool passthrough = false; /* output is a copy of the long frame */
};

class HdrMerger {
public:
  /* `long_img`, `short_img`: CV_8UC3 or CV_8UC4 of the same size and type; `color_offset` is
   * the index of the first colour byte (1 for xRGB/xBGR, else 0). `out` must be allocated
   * with the same size and type and must not alias an input. */
  void merge(const cv::Mat &long_img, const cv::Mat &short_img, int color_offset,
             const MergeParams &params, cv::Mat &out, MergeStats *stats = nullptr);

  const PairAnalysis &lastAnalysis() const { return analysis_; }

  /* Row kernels of the fusion (null: the ones chosen for this CPU); for the test that
   * compares the AVX2 and the portable builds. */
  void useFusionKernels(const FusionKernels *k) { fusion_.useKernels(k); }

private:
  PairAnalyzer analyzer_;
  PairAnalysis analysis_;
  HsvMerger hsv_;
  ExposureFusion fusion_;
};

} // namespace hdr
} // namespace sf
