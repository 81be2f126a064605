#include "specular/sparse_components.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>

namespace sf {
namespace specular {

namespace {
constexpr size_t kFloodFillMaxPixels = 512 * 512; /* above: OpenCV for dense masks */
}

int SparseComponents::label(const cv::Mat &mask) {
  CV_Assert(mask.type() == CV_8UC1);
  const int W = mask.cols, H = mask.rows;
  regions_.clear();
  /* Large dense masks (the full-resolution highlight mask of a still image): OpenCV's
   * block-based labelling is faster there than a per-pixel flood fill. On the sparse grids of
   * video (at most 240x135 at 1080p) the flood fill is faster even when dense: protect-white
   * took 0.31 instead of 0.48 ms on the demo scene's arm (measured). */
  if (mask.total() > kFloodFillMaxPixels &&
      (int64_t)cv::countNonZero(mask) * 16 > (int64_t)mask.total()) {
    const int n = cv::connectedComponentsWithStats(mask, labels_, stats_, centroids_, 8, CV_32S);
    for (int i = 1; i < n; ++i) {
      const int *st = stats_.ptr<int>(i);
      regions_.push_back({st[cv::CC_STAT_LEFT], st[cv::CC_STAT_TOP],
                          st[cv::CC_STAT_LEFT] + st[cv::CC_STAT_WIDTH] - 1,
                          st[cv::CC_STAT_TOP] + st[cv::CC_STAT_HEIGHT] - 1, st[cv::CC_STAT_AREA]});
    }
    return (int)regions_.size();
  }
  labels_.create(mask.size(), CV_32S);
  labels_.setTo(0);
  for (int y = 0; y < H; ++y) {
    const uint8_t *m = mask.ptr<uint8_t>(y);
    const int *l = labels_.ptr<int>(y);
    for (int x = 0; x < W; ++x) {
      if (!m[x] || l[x])
        continue;
      const int id = (int)regions_.size() + 1;
      Region r{x, y, x, y, 0};
      labels_.at<int>(y, x) = id;
      stack_.assign(1, y * W + x);
      while (!stack_.empty()) {
        const int p = stack_.back();
        stack_.pop_back();
        const int py = p / W, px = p % W;
        r.left = std::min(r.left, px);
        r.right = std::max(r.right, px);
        r.top = std::min(r.top, py);
        r.bottom = std::max(r.bottom, py);
        ++r.area;
        for (int ny = std::max(0, py - 1); ny <= std::min(H - 1, py + 1); ++ny) {
          const uint8_t *mm = mask.ptr<uint8_t>(ny);
          int *ll = labels_.ptr<int>(ny);
          for (int nx = std::max(0, px - 1); nx <= std::min(W - 1, px + 1); ++nx)
            if (mm[nx] && !ll[nx]) {
              ll[nx] = id;
              stack_.push_back(ny * W + nx);
            }
        }
      }
      regions_.push_back(r);
    }
  }
  return (int)regions_.size();
}

} // namespace specular
} // namespace sf
