#include "specular/white_objects.h"

#include "specular/pixel_access.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

namespace {
constexpr int kGrid = 8;
}

int WhiteObjectGuard::protect(const cv::Mat &in) {
  const int step = colourPixelStep(in);
  n_ = 0;
  const int gw = (in.cols + kGrid - 1) / kGrid, gh = (in.rows + kGrid - 1) / kGrid;
  grid_.create(gh, gw, CV_8UC1);
  gmin_.create(gh, gw, CV_8UC1);
  /* (M - m) <= f M with integer M - m is (M - m) <= floor(f M): one table per fraction, so the
   * sample loop has no floating point */
  uint8_t grow_lim[256], seed_lim[256];
  for (int M = 0; M < 256; ++M) {
    grow_lim[M] = (uint8_t)std::clamp(std::floor(params_.grow_saturation * M + 1e-9), 0.0, 255.0);
    seed_lim[M] = (uint8_t)std::clamp(std::floor(params_.max_saturation * M + 1e-9), 0.0, 255.0);
  }
  const int grow_level = params_.grow_level;
  int64_t min_sum = 0;
  for (int gy = 0; gy < gh; ++gy) {
    const uint8_t *row = in.ptr<uint8_t>(std::min(in.rows - 1, gy * kGrid + kGrid / 2));
    uint8_t *g = grid_.ptr<uint8_t>(gy);
    uint8_t *gm = gmin_.ptr<uint8_t>(gy);
    /* __builtin_prefetch of the next sample row: the rows are 8 apart, beyond the reach of
     * the hardware prefetcher's stream */
    if (gy + 1 < gh) {
      const uint8_t *next = in.ptr<uint8_t>(std::min(in.rows - 1, (gy + 1) * kGrid + kGrid / 2));
      for (int off = 0; off < in.cols * step; off += 64)
        __builtin_prefetch(next + off);
    }
    for (int gx = 0; gx < gw; ++gx) {
      const uint8_t *p = row + std::min(in.cols - 1, gx * kGrid + kGrid / 2) * step;
      const int m = std::min({p[0], p[1], p[2]}), M = std::max({p[0], p[1], p[2]});
      gm[gx] = (uint8_t)m;
      min_sum += m;
      /* bit 0: may be grown into; bit 1: achromatic enough to seed */
      g[gx] = (uint8_t)(((m >= grow_level && M - m <= grow_lim[M]) ? 1 : 0) |
                        ((M - m <= seed_lim[M]) ? 2 : 0));
    }
  }
  /* "Bright" is relative to the exposure: a dim frame's white sleeve is far below min_level.
   * Seeds need min_level, or relative_level times the frame's mean min(R,G,B) when that is
   * lower, but never less than half of min_level (in the dark, everything is achromatic). */
  const double mean_min = (double)min_sum / std::max(1, gw * gh);
  seed_level_ = (int)std::lround(std::clamp(params_.relative_level * mean_min,
                                            0.5 * params_.min_level, (double)params_.min_level));
  for (int gy = 0; gy < gh; ++gy) {
    uint8_t *g = grid_.ptr<uint8_t>(gy);
    const uint8_t *gm = gmin_.ptr<uint8_t>(gy);
    /* 2 = seed (bright, achromatic), 1 = may be grown into, 0 = neither */
    for (int gx = 0; gx < gw; ++gx)
      g[gx] = ((g[gx] & 2) && gm[gx] >= seed_level_) ? 2 : (g[gx] & 1);
  }
  const double min_area = params_.min_area * (double)gw * gh;
  /* Regions are joined across gaps of up to 2 * bridge grid steps (the arm's coloured rings,
   * which cut the sleeve into segments, some of them in shade with no bright seed). */
  const int b = std::max(0, params_.bridge);
  if (b > 0)
    cv::dilate(grid_, bridged_, cv::getStructuringElement(cv::MORPH_RECT, {2 * b + 1, 2 * b + 1}));
  const int n = components_.label(b > 0 ? bridged_ : grid_);
  /* seeds per region */
  seeds_.assign(n + 1, 0);
  for (int gy = 0; gy < gh; ++gy) {
    const uint8_t *g = grid_.ptr<uint8_t>(gy);
    const int *l = components_.labels().ptr<int>(gy);
    for (int gx = 0; gx < gw; ++gx)
      if (g[gx] == 2)
        seeds_[l[gx]]++;
  }
  keep_.create(grid_.size(), CV_8UC1);
  keep_.setTo(0);
  bool any = false;
  for (int i = 1; i <= n; ++i)
    if (seeds_[i] >= std::max(4.0, min_area)) {
      const cv::Rect g = components_.region(i).box();
      keep_(g).setTo(255, (components_.labels()(g) == i) & (grid_(g) > 0));
      any = true;
    }
  box_ = cv::Rect();
  runs_.clear();
  size_ = in.size();
  if (!any)
    return 0;
  /* One grid step of margin covers the object's anti-aliased border. */
  cv::dilate(keep_, keep_, cv::Mat());
  /* The protected pixels as runs of grid cells along each grid row (8-pixel-high rectangles):
   * a diagonal arm's bounding box is most of the frame, its runs are little more than the arm,
   * and every pixel of a run is protected, so saving and restoring are plain copies. */
  const cv::Rect frame(0, 0, in.cols, in.rows);
  for (int gy = 0; gy < gh; ++gy) {
    const uint8_t *k = keep_.ptr<uint8_t>(gy);
    for (int gx = 0; gx < gw;) {
      if (!k[gx]) {
        ++gx;
        continue;
      }
      const int start = gx;
      while (gx < gw && k[gx])
        ++gx;
      const cv::Rect r = cv::Rect(start * kGrid, gy * kGrid, (gx - start) * kGrid, kGrid) & frame;
      runs_.push_back(r);
      box_ |= r;
      n_ += r.area();
    }
  }
  saved_.create(in.size(), in.type());
  for (const cv::Rect &r : runs_)
    in(r).copyTo(saved_(r));
  return n_;
}

int WhiteObjectGuard::clear(cv::Mat &m) const {
  if (n_ == 0 || m.size() != size_)
    return 0;
  int cleared = 0;
  for (const cv::Rect &r : runs_) {
    cv::Mat d = m(r);
    cleared += cv::countNonZero(d);
    d.setTo(0);
  }
  return cleared;
}

void WhiteObjectGuard::restore(cv::Mat &frame, cv::Mat *removed) const {
  if (n_ == 0 || frame.size() != size_ || frame.type() != saved_.type())
    return;
  const bool rm = removed && removed->size() == frame.size();
  for (const cv::Rect &r : runs_) {
    cv::Mat dst = frame(r);
    saved_(r).copyTo(dst);
    if (rm)
      (*removed)(r).setTo(0);
  }
}

} // namespace specular
} // namespace sf
