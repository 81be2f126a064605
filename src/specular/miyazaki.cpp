#include "specular/miyazaki.h"

#include "specular/pixel_access.h"
#include "specular/row_kernels.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

namespace {
constexpr float kSqrt3_2 = 0.86602540378f;
constexpr float kInvSqrt3 = 0.57735026919f;

/* Fixed-point units of q = m3 / s: as fine as 16 bits allow for the largest ratio a voter can
 * have (m3 <= 255 over s >= s_floor), at most 1/1024 (the removed amount then carries at most
 * 0.13 levels of rounding). */
/* Tallest shared window of the pair kernel (RowKernels::vmin2): radius up to 6. */
constexpr int kMaxPairRows = 12;

float ratioFixedPoint(double s_floor) {
  const double qmax = 255.0 / std::max(s_floor, 1e-3);
  return (float)std::min(1024.0, std::floor(65534.0 / qmax));
}
} // namespace

cv::Vec3f rgbToM(const cv::Vec3f &c) {
  return {c[0] - 0.5f * c[1] - 0.5f * c[2], kSqrt3_2 * (c[1] - c[2]), (c[0] + c[1] + c[2]) / 3.0f};
}

cv::Vec3f mToRgb(const cv::Vec3f &m) {
  return {m[2] + (2.0f / 3.0f) * m[0], m[2] - m[0] / 3.0f + m[1] * kInvSqrt3,
          m[2] - m[0] / 3.0f - m[1] * kInvSqrt3};
}

void Miyazaki::runFloat(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  const RowKernels &K = rowKernels();
  const int step = in.channels();
  const float s_floor = (float)params_.min_saturation;
  /* q_d in fixed point, widened by the noise tolerance. */
  const float qfix = ratioFixedPoint(params_.min_saturation);
  const float qscale = (float)(1.0 + params_.tolerance) / qfix;
  /* Pass 1: the ratio q = m3 / s per pixel (fixed point; 65535 = does not vote). */
  q_.create(in.size(), CV_16UC1);
  m3row_.resize(in.cols);
  ncsrow_.resize(in.cols);
  for (int y = 0; y < in.rows; ++y)
    K.ratio[step == 4 ? 1 : 0](in.ptr<uint8_t>(y), q_.ptr<uint16_t>(y), m3row_.data(),
                               ncsrow_.data(), in.cols, s_floor, qfix, 0.0f);
  /* The filter in M space: local minimum of the ratio (a separable rectangle erosion). */
  const int k = 2 * params_.radius + 1;
  cv::erode(q_, qmin_, cv::getStructuringElement(cv::MORPH_RECT, {k, k}), {-1, -1}, 1,
            cv::BORDER_REPLICATE);
  /* Pass 2: m3_d = min(m3, q_d s); back to RGB (exact float rotation, unclipped). */
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t>(y);
    const uint16_t *qd = qmin_.ptr<uint16_t>(y);
    uint8_t *rm = removed ? removed->ptr<uint8_t>(y) : nullptr;
    float *o = out.ptr<float>(y);
    for (int x = 0; x < in.cols; ++x, p += step, o += 3) {
      const cv::Vec3f mv = rgbToM(cv::Vec3f(p[0], p[1], p[2]));
      const float s = std::sqrt(mv[0] * mv[0] + mv[1] * mv[1]);
      /* No voter in the window (achromatic surroundings): nothing to compare with, keep. */
      const float m3d = qd[x] == 65535 ? mv[2] : std::min(mv[2], qd[x] * qscale * s);
      const cv::Vec3f rgb = mToRgb(cv::Vec3f(mv[0], mv[1], m3d));
      for (int c = 0; c < 3; ++c)
        o[c] = rgb[c] * (1.0f / 255.0f);
      if (rm)
        rm[x] = clampU8((int)(mv[2] - m3d + 0.5f));
    }
  }
}

void Miyazaki::runU8(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  const RowKernels &K = rowKernels();
  const int cn = in.channels() == 4 ? 1 : 0;
  const int W = in.cols, H = in.rows, r = std::max(0, params_.radius), R = 2 * r + 1;
  const float s_floor = (float)params_.min_saturation;
  const float qfix = ratioFixedPoint(params_.min_saturation);
  const float qscale = (float)(1.0 + params_.tolerance) / qfix;
  /* Output rows are finished in pairs (their windows share 2 radius rows, so the vertical
   * minimum of both costs 2 radius + 2 row loads instead of twice 2 radius + 1): the rings hold
   * 2 radius + 2 rows. */
  const int S = R + 1;
  const size_t ring = (size_t)S * W;
  ring_hmin_.resize(ring);
  ring_m3_.resize(ring);
  ring_ncs_.resize(ring);
  qpad_.resize((size_t)W + 2 * r);
  vmin_.resize(2 * (size_t)W);
  dd_.resize(W);
  rows_.resize(R);
  const bool pairs = r >= 1 && 2 * r <= kMaxPairRows;
  auto hminRow = [&](int yy) { return ring_hmin_.data() + (size_t)(yy % S) * W; };
  auto finish = [&](int yo, const uint16_t *qd) {
    const size_t slot = (size_t)(yo % S) * W;
    uint8_t *d = removed ? removed->ptr<uint8_t>(yo) : dd_.data();
    K.clampSubtract[cn](in.ptr<uint8_t>(yo), ring_m3_.data() + slot, ring_ncs_.data() + slot, qd, W,
                        d, out.ptr<uint8_t>(yo));
  };
  /* In place is safe: output row yo is written after input row yo + r (+ 1) was read, and rows
   * are only read once (their ratios, m3 and s stay in the rings). */
  for (int y = 0; y < H + r; ++y) {
    if (y < H) {
      const size_t slot = (size_t)(y % S) * W;
      uint16_t *q = qpad_.data() + r;
      K.ratio[cn](in.ptr<uint8_t>(y), q, ring_m3_.data() + slot, ring_ncs_.data() + slot, W,
                  s_floor, qfix, qscale);
      for (int i = 0; i < r; ++i) { /* BORDER_REPLICATE */
        qpad_[i] = q[0];
        q[W + i] = q[W - 1];
      }
      K.hmin16(qpad_.data(), ring_hmin_.data() + slot, W, R);
    }
    const int yo = y - r;
    if (yo < 0)
      continue;
    /* Rows outside the image replicate the edge row: the minimum over the rows inside. */
    if (pairs && (yo & 1)) {
      /* the pair (yo - 1, yo): common rows [yo - r, yo - 1 + r], plus one row above / below */
      const int a = yo - 1;
      const int c0 = std::max(0, a + 1 - r), c1 = std::min(H - 1, a + r);
      int n = 0;
      for (int yy = c0; yy <= c1; ++yy)
        rows_[n++] = hminRow(yy);
      const uint16_t *top = a - r >= 0 ? hminRow(a - r) : rows_[0];
      const uint16_t *bottom = yo + r <= H - 1 ? hminRow(yo + r) : rows_[0];
      K.vmin2(rows_.data(), n, top, bottom, vmin_.data(), vmin_.data() + W, W);
      finish(a, vmin_.data());
      finish(yo, vmin_.data() + W);
    } else if (!pairs || yo == H - 1) {
      /* single rows: no window to share, a window too tall for the pair kernel, or the last
       * row of an odd height (an even row otherwise waits for its partner) */
      const int y0 = std::max(0, yo - r), y1 = std::min(H - 1, yo + r);
      int n = 0;
      for (int yy = y0; yy <= y1; ++yy)
        rows_[n++] = hminRow(yy);
      K.vmin16(rows_.data(), n, vmin_.data(), W);
      finish(yo, vmin_.data());
    }
  }
}

void Miyazaki::apply(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  colourPixelStep(in);
  checkOutput(in, out);
  if (removed)
    removed->create(in.size(), CV_8UC1);
  if (out.type() == CV_32FC3)
    runFloat(in, out, removed);
  else
    runU8(in, out, removed);
}

} // namespace specular
} // namespace sf
