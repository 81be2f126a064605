#include "hdr/hdr_merge.h"

namespace sf {
namespace hdr {

void HdrMerger::merge(const cv::Mat &L, const cv::Mat &S, int off, const MergeParams &p, cv::Mat &O,
                      MergeStats *stats) {
  CV_Assert(!L.empty() && L.size() == S.size() && L.type() == S.type());
  CV_Assert(O.size() == L.size() && O.type() == L.type());
  CV_Assert(O.data != L.data && O.data != S.data);
  /* hsv needs no thumbnails: only the level ratio and, for deghosting, the motion map */
  analyzer_.analyze(L, S, off, p.analysis, p.deghost, analysis_, p.method == Method::Fusion);
  bool passthrough = false;
  if (p.method == Method::Hsv) {
    if (analysis_.exposure_ratio < p.hsv_min_level_ratio) {
      L.copyTo(O);
      passthrough = true;
    } else {
      hsv_.merge(L, S, off, p.hsv, p.deghost ? &analysis_.motion : nullptr, analysis_.block, O);
    }
  } else {
    fusion_.merge(L, S, off, analysis_, p.fusion, p.deghost, O);
  }
  if (stats) {
    stats->level_ratio = analysis_.exposure_ratio;
    stats->motion_fraction = analysis_.motion_fraction;
    stats->long_mean = analysis_.long_mean;
    stats->short_mean = analysis_.short_mean;
    stats->passthrough = passthrough;
  }
}

} // namespace hdr
} // namespace sf
