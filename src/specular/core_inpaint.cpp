#include "specular/core_inpaint.h"

#include "specular/pixel_access.h"
#include "specular/row_kernels.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>

namespace sf {
namespace specular {

namespace {
constexpr int kTile = 8;
}

int CoreInpaint::findCores(const cv::Mat &in) {
  colourPixelStep(in);
  /* One pass: the core mask, its count and its bounding box. */
  const RowKernels &K = rowKernels();
  const int level = std::clamp(params_.clip_level, 0, 255);
  cores_.create(in.size(), CV_8UC1);
  n_cores_ = 0;
  int x0 = in.cols, x1 = -1, y0 = in.rows, y1 = -1;
  for (int y = 0; y < in.rows; ++y) {
    const int n = K.cores[in.channels() == 4 ? 1 : 0](in.ptr<uint8_t>(y), in.cols, level,
                                                      cores_.ptr<uint8_t>(y), &x0, &x1);
    if (n) {
      n_cores_ += n;
      y0 = std::min(y0, y);
      y1 = y;
    }
  }
  roi_ = n_cores_ ? cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1) : cv::Rect();
  return n_cores_;
}

void CoreInpaint::fill(cv::Mat &img, const cv::Mat *removed, int clean_below) {
  holes_.create(img.size(), CV_8UC1);
  holes_.setTo(0);
  if (n_cores_ == 0 || cores_.size() != img.size())
    return;
  const int step = colourPixelStep(img);
  /* Work in the cores' bounding box grown by the margin and two tiles of context. */
  const int grow = params_.margin + 2 * kTile;
  cv::Rect r(roi_.x - grow, roi_.y - grow, roi_.width + 2 * grow, roi_.height + 2 * grow);
  r &= cv::Rect(0, 0, img.cols, img.rows);
  /* Align to the tile grid of the whole image so tiles never straddle the ROI edge. */
  const int tx0 = r.x / kTile, ty0 = r.y / kTile;
  const int tx1 = (r.x + r.width + kTile - 1) / kTile, ty1 = (r.y + r.height + kTile - 1) / kTile;
  r = cv::Rect(tx0 * kTile, ty0 * kTile, (tx1 - tx0) * kTile, (ty1 - ty0) * kTile) &
      cv::Rect(0, 0, img.cols, img.rows);
  const int m = params_.margin;
  cv::Mat hole = holes_(r);
  if (m > 0)
    cv::dilate(cores_(r), hole, cv::getStructuringElement(cv::MORPH_RECT, {2 * m + 1, 2 * m + 1}));
  else
    cores_(r).copyTo(hole);

  /* Tile means of the non-hole pixels. */
  const int tw = tx1 - tx0, th = ty1 - ty0;
  tiles_.assign((size_t)tw * th, cv::Vec4f(0, 0, 0, 0));
  for (int y = r.y; y < r.y + r.height; ++y) {
    const uint8_t *p = img.ptr<uint8_t>(y) + r.x * step;
    const uint8_t *h = holes_.ptr<uint8_t>(y) + r.x;
    const uint8_t *rm = removed && !removed->empty() ? removed->ptr<uint8_t>(y) + r.x : nullptr;
    cv::Vec4f *trow = &tiles_[(size_t)(y / kTile - ty0) * tw];
    for (int x = 0; x < r.width; ++x, p += step)
      if (!h[x] && (!rm || rm[x] < clean_below)) {
        cv::Vec4f &t = trow[x / kTile];
        t[0] += p[0];
        t[1] += p[1];
        t[2] += p[2];
        t[3] += 1;
      }
  }
  int known = 0;
  for (auto &t : tiles_)
    if (t[3] > 0) {
      t = cv::Vec4f(t[0] / t[3], t[1] / t[3], t[2] / t[3], 1);
      ++known;
    }
  if (known == 0) { /* nothing but cores (e.g. an all-white frame): no colour to propagate */
    hole.setTo(0);
    return;
  }
  /* Tiles inside large cores: grow the known colour inwards from the 8 neighbours. */
  for (bool changed = true; changed;) {
    changed = false;
    next_ = tiles_;
    for (int ty = 0; ty < th; ++ty)
      for (int tx = 0; tx < tw; ++tx) {
        if (tiles_[(size_t)ty * tw + tx][3] > 0)
          continue;
        cv::Vec4f acc(0, 0, 0, 0);
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int x = tx + dx, y = ty + dy;
            if (x < 0 || y < 0 || x >= tw || y >= th)
              continue;
            const cv::Vec4f &n = tiles_[(size_t)y * tw + x];
            if (n[3] > 0)
              acc += cv::Vec4f(n[0], n[1], n[2], 1);
          }
        if (acc[3] > 0) {
          next_[(size_t)ty * tw + tx] =
              cv::Vec4f(acc[0] / acc[3], acc[1] / acc[3], acc[2] / acc[3], 1);
          changed = true;
        }
      }
    tiles_.swap(next_);
  }
  /* Fill: bilinear interpolation between tile centres. */
  for (int y = r.y; y < r.y + r.height; ++y) {
    uint8_t *p = img.ptr<uint8_t>(y) + r.x * step;
    const uint8_t *h = holes_.ptr<uint8_t>(y) + r.x;
    const float fy = std::clamp((y + 0.5f) / kTile - 0.5f - ty0, 0.0f, (float)(th - 1));
    const int iy = std::min((int)fy, th - 1), iy1 = std::min(iy + 1, th - 1);
    const float wy = fy - iy;
    for (int x = 0; x < r.width; ++x, p += step) {
      if (!h[x])
        continue;
      const float fx = std::clamp((r.x + x + 0.5f) / kTile - 0.5f - tx0, 0.0f, (float)(tw - 1));
      const int ix = std::min((int)fx, tw - 1), ix1 = std::min(ix + 1, tw - 1);
      const float wx = fx - ix;
      const cv::Vec4f &a = tiles_[(size_t)iy * tw + ix], &b = tiles_[(size_t)iy * tw + ix1];
      const cv::Vec4f &c = tiles_[(size_t)iy1 * tw + ix], &d = tiles_[(size_t)iy1 * tw + ix1];
      for (int ch = 0; ch < 3; ++ch) {
        const float v =
            (1 - wy) * ((1 - wx) * a[ch] + wx * b[ch]) + wy * ((1 - wx) * c[ch] + wx * d[ch]);
        p[ch] = clampU8((int)(v + 0.5f));
      }
    }
  }
}

} // namespace specular
} // namespace sf
