#include "hdr/pair_analysis.h"
#include "hdr/fusion_kernels.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

namespace sf {
namespace hdr {

namespace {

inline int luma3(const uint8_t *p) {
  return (p[0] + p[1] + p[2]) / 3;
}

/* Channel means of the first `ncells` full 8-pixel cells of an accumulated row (16-bit sums
 * of at most 8 rows, so a cell's sum stays below 2^15), 4 floats stored per cell (the 4th is
 * overwritten by the next cell, so the caller leaves the last cell of the row to the scalar
 * loop). Returns the number of cells done. Same values as the scalar loop: integer sums,
 * converted exactly and multiplied by the same `inv`. */
int cellSums8(const uint16_t *acc, int nch, int color_offset, int ncells, float inv, float *out) {
  int cx = 0;
#if CV_SIMD128
  const cv::v_float32x4 vinv = cv::v_setall_f32(inv);
  if (nch == 3) {
    /* lane i of vector k holds colour (8k + i) % 3: 0/1 masks pick one colour per dot product */
    alignas(16) static const short mask[3][3][8] = {
        {{1, 0, 0, 1, 0, 0, 1, 0}, {0, 1, 0, 0, 1, 0, 0, 1}, {0, 0, 1, 0, 0, 1, 0, 0}},
        {{0, 1, 0, 0, 1, 0, 0, 1}, {0, 0, 1, 0, 0, 1, 0, 0}, {1, 0, 0, 1, 0, 0, 1, 0}},
        {{0, 0, 1, 0, 0, 1, 0, 0}, {1, 0, 0, 1, 0, 0, 1, 0}, {0, 1, 0, 0, 1, 0, 0, 1}}};
    cv::v_int16x8 m[3][3];
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k)
        m[c][k] = cv::v_load(mask[c][k]);
    for (; cx < ncells; ++cx) {
      const short *q = reinterpret_cast<const short *>(acc + 24 * cx);
      const cv::v_int16x8 v0 = cv::v_load(q), v1 = cv::v_load(q + 8), v2 = cv::v_load(q + 16);
      cv::v_float32x4 f[3];
      for (int c = 0; c < 3; ++c)
        f[c] = cv::v_cvt_f32(
            cv::v_dotprod(v0, m[c][0], cv::v_dotprod(v1, m[c][1], cv::v_dotprod(v2, m[c][2]))));
      cv::v_store(out + 3 * cx, cv::v_reduce_sum4(f[0], f[1], f[2], f[2]) * vinv);
    }
  } else {
    for (; cx < ncells; ++cx) {
      const ushort *q = acc + 32 * cx;
      const cv::v_uint16x8 s =
          cv::v_load(q) + cv::v_load(q + 8) + cv::v_load(q + 16) + cv::v_load(q + 24);
      cv::v_uint32x4 lo, hi;
      cv::v_expand(s, lo, hi);
      cv::v_float32x4 r = cv::v_cvt_f32(cv::v_reinterpret_as_s32(lo + hi)) * vinv;
      if (color_offset == 1)
        r = cv::v_rotate_right<1>(r);
      cv::v_store(out + 3 * cx, r);
    }
  }
#else
  (void)acc, (void)nch, (void)color_offset, (void)ncells, (void)inv, (void)out;
#endif
  return cx;
}

} // namespace

void blockThumbnail(const cv::Mat &img, int color_offset, int block, cv::Mat &thumb, int row_step) {
  CV_Assert(img.type() == CV_8UC3 || img.type() == CV_8UC4);
  CV_Assert(block > 0 && row_step > 0 && row_step <= block && block * 255 / row_step < 65536);
  const int w = img.cols, h = img.rows, nch = img.channels();
  const int lw = (w + block - 1) / block, lh = (h + block - 1) / block;
  thumb.create(lh, lw, CV_32FC3);
  thread_local std::vector<uint16_t> acc;
  acc.resize(static_cast<size_t>(w) * nch);
  for (int cy = 0; cy < lh; ++cy) {
    std::fill(acc.begin(), acc.end(), 0);
    const int y0 = cy * block, y1 = std::min(h, y0 + block);
    /* every row_step-th row of the cell (at least one) */
    int nrows = 0;
    for (int y = y0 + (y1 - y0 > row_step / 2 ? row_step / 2 : 0); y < y1; y += row_step) {
      fusionKernels().accumulate(img.ptr<uint8_t>(y), acc.data(), w * nch);
      ++nrows;
    }
    float *out = thumb.ptr<float>(cy);
    int cx = 0;
    if (block == 8)
      cx = cellSums8(acc.data(), nch, color_offset, std::min(lw - 1, w / 8),
                     1.f / static_cast<float>(8 * nrows), out);
    for (; cx < lw; ++cx) {
      const int x0 = cx * block, x1 = std::min(w, x0 + block);
      uint32_t a = 0, b = 0, c = 0;
      for (int x = x0; x < x1; ++x) {
        const uint16_t *q = &acc[static_cast<size_t>(x) * nch + color_offset];
        a += q[0];
        b += q[1];
        c += q[2];
      }
      const float inv = 1.f / static_cast<float>((x1 - x0) * nrows);
      out[3 * cx] = a * inv;
      out[3 * cx + 1] = b * inv;
      out[3 * cx + 2] = c * inv;
    }
  }
}

double meanLuma(const cv::Mat &img, int color_offset, int step) {
  CV_Assert(img.type() == CV_8UC3 || img.type() == CV_8UC4);
  step = std::max(1, step);
  const int nch = img.channels();
  uint64_t sum = 0, n = 0;
  for (int y = step / 2; y < img.rows; y += step) {
    const uint8_t *row = img.ptr<uint8_t>(y) + color_offset;
    for (int x = step / 2; x < img.cols; x += step) {
      const uint8_t *p = row + x * nch;
      sum += p[0] + p[1] + p[2];
      ++n;
    }
  }
  if (n == 0) { /* tiny image: use pixel (0,0) */
    const uint8_t *p = img.ptr<uint8_t>(0) + color_offset;
    return (p[0] + p[1] + p[2]) / 3.0;
  }
  return static_cast<double>(sum) / (3.0 * n);
}

void PairAnalyzer::analyze(const cv::Mat &long_img, const cv::Mat &short_img, int color_offset,
                           const PairAnalysisParams &params, bool with_motion, PairAnalysis &out,
                           bool with_thumbnails) {
  CV_Assert(long_img.size() == short_img.size() && long_img.type() == short_img.type());
  const int block = params.block;
  out.block = block;
  out.full = long_img.size();
  if (with_thumbnails) {
    const int row_step = std::max(1, std::min(2, block / 2));
    blockThumbnail(long_img, color_offset, block, out.long_thumb, row_step);
    blockThumbnail(short_img, color_offset, block, out.short_thumb, row_step);
    out.low = out.long_thumb.size();
  } else {
    out.long_thumb.release();
    out.short_thumb.release();
    out.low = cv::Size((long_img.cols + block - 1) / block, (long_img.rows + block - 1) / block);
  }

  /* Joint histogram of (short, long) luma on a sparse full-resolution grid: the per-bin
   * median is the IMF. Pixels (not thumbnails) so that edges do not bias the curve. */
  const int nch = long_img.channels();
  const int w = long_img.cols, h = long_img.rows;
  const int step = (w * h > 64 * 64) ? 4 : 1;
  const int imf_ystep = (w * h > 512 * 512) ? 8 : step; /* ~65k samples at 1080p */
  std::fill(joint_.begin(), joint_.end(), 0u);
  if (luma_of_sum_[765] == 0) /* luma3 by the sum of the colour bytes, without a division */
    for (int v = 0; v < 766; ++v)
      luma_of_sum_[v] = static_cast<uint8_t>(v / 3);
  double sum_l = 0, sum_s = 0, all_l = 0, all_s = 0;
  uint64_t all_n = 0;
  for (int y = imf_ystep / 2; y < h; y += imf_ystep) {
    const uint8_t *rl = long_img.ptr<uint8_t>(y) + color_offset;
    const uint8_t *rs = short_img.ptr<uint8_t>(y) + color_offset;
    for (int x = step / 2; x < w; x += step) {
      const uint8_t *pl = rl + x * nch, *ps = rs + x * nch;
      const int l = luma_of_sum_[pl[0] + pl[1] + pl[2]], s = luma_of_sum_[ps[0] + ps[1] + ps[2]];
      joint_[(s >> 2) * 64 + (l >> 2)]++;
      all_l += l;
      all_s += s;
      ++all_n;
      if (l >= 16 && l <= 235 && s >= 4) {
        sum_l += l;
        sum_s += s;
      }
    }
  }
  out.exposure_ratio = sum_s > 0 ? sum_l / sum_s : 1.0;
  out.long_mean = all_n ? all_l / all_n : 0.0;
  out.short_mean = all_n ? all_s / all_n : 0.0;

  float centre[64];
  bool valid[64];
  for (int sb = 0; sb < 64; ++sb) {
    const uint32_t *hrow = &joint_[sb * 64];
    uint32_t total = 0;
    for (int lb = 0; lb < 64; ++lb)
      total += hrow[lb];
    valid[sb] = total >= 4;
    centre[sb] = 0.f;
    if (!valid[sb])
      continue;
    /* grouped median: interpolate inside the bin that crosses half the count */
    const double half = 0.5 * total;
    uint32_t acc = 0;
    for (int lb = 0; lb < 64; ++lb) {
      if (acc + hrow[lb] >= half) {
        const double frac = hrow[lb] ? (half - acc) / hrow[lb] : 0.5;
        centre[sb] = static_cast<float>(4.0 * (lb + frac));
        break;
      }
      acc += hrow[lb];
    }
  }
  /* Fill the curve at the 64 bin centres, then monotone, then to 256 entries. */
  int first = -1, last = -1;
  for (int sb = 0; sb < 64; ++sb)
    if (valid[sb]) {
      if (first < 0)
        first = sb;
      last = sb;
    }
  float curve[64];
  if (first < 0) {
    for (int sb = 0; sb < 64; ++sb)
      curve[sb] = sb * 4.f + 2.f;
  } else {
    for (int sb = 0; sb < 64; ++sb) {
      if (valid[sb]) {
        curve[sb] = centre[sb];
        continue;
      }
      if (sb < first) { /* towards black: scale down to 0 */
        curve[sb] = centre[first] * (sb * 4.f + 2.f) / (first * 4.f + 2.f);
      } else if (sb > last) { /* beyond the brightest short level seen: hold */
        curve[sb] = centre[last];
      } else {
        int a = sb - 1, b = sb + 1;
        while (!valid[a])
          --a;
        while (!valid[b])
          ++b;
        const float t = static_cast<float>(sb - a) / (b - a);
        curve[sb] = centre[a] + t * (centre[b] - centre[a]);
      }
    }
    for (int sb = 1; sb < 64; ++sb)
      curve[sb] = std::max(curve[sb], curve[sb - 1]);
  }
  for (int v = 0; v < 256; ++v) {
    const float f = (v - 2.f) / 4.f;
    const int a = std::clamp(static_cast<int>(std::floor(f)), 0, 63);
    const int b = std::min(63, a + 1);
    const float t = std::clamp(f - a, 0.f, 1.f);
    out.imf[v] = std::min(255.f, curve[a] + t * (curve[b] - curve[a]));
  }

  if (!with_motion && !with_thumbnails) {
    out.long_clip.release();
    out.motion.create(out.low, CV_8U);
    out.motion.setTo(0);
    out.motion_fraction = 0.0;
    return;
  }

  /* Second sparse pass: per cell the fraction of
   * clipped long pixels and, for motion, the mean |long - IMF(short)| over unclipped long
   * pixels and the fraction of pixels clipped in the long frame although the short one
   * predicts a level well below the clip (something bright moved in). Integer maths. */
  const int lw = out.low.width, lh = out.low.height;
  const size_t ncell = static_cast<size_t>(lw) * lh;
  cell_n_.assign(ncell, 0);
  cell_clip_.assign(ncell, 0);
  cell_bad_.assign(ncell, 0);
  cell_mad_.assign(ncell, 0);
  cell_pred_.assign(ncell, 0);
  int16_t imf16[256];
  for (int v = 0; v < 256; ++v)
    imf16[v] = static_cast<int16_t>(std::lround(out.imf[v]));
  /* indexed by the sum of the three colour bytes: luma3 and IMF(luma3) without a division */
  for (int v = 0; v < 766; ++v)
    imf_of_sum_[v] = imf16[v / 3];
  /* every second column of every fourth row: 8 samples per 8x8 cell */
  const int mstep = (block >= 4) ? 2 : 1, ystep = (block >= 8) ? 4 : mstep;
  const int clip = params.clip_level;
  int shift = 0;
  while ((1 << shift) < block)
    ++shift;
  const bool pow2 = (1 << shift) == block;
  for (int y = (ystep > 1 && h > 2) ? 1 : 0; y < h; y += ystep) {
    const uint8_t *rl = long_img.ptr<uint8_t>(y) + color_offset;
    const uint8_t *rs = short_img.ptr<uint8_t>(y) + color_offset;
    const size_t base = static_cast<size_t>(y / block) * lw;
    uint32_t *cn = &cell_n_[base], *cc = &cell_clip_[base], *cb = &cell_bad_[base];
    uint32_t *cm = &cell_mad_[base], *cp = &cell_pred_[base];
    int x = 0;
    if (block == 8 && mstep == 2) {
      /* whole cells: four samples each, summed in registers (same sums as the loop below) */
      for (int cx = 0; x + 8 <= w; ++cx, x += 8) {
        uint32_t np = 0, nc = 0, nb = 0, mad = 0;
        for (int k = 0; k < 4; ++k) {
          const uint8_t *pl = rl + (x + 2 * k) * nch, *ps = rs + (x + 2 * k) * nch;
          const int l0 = pl[0], l1 = pl[1], l2 = pl[2];
          const int vmax = std::max(l0, std::max(l1, l2));
          const int l = luma_of_sum_[l0 + l1 + l2], p = imf_of_sum_[ps[0] + ps[1] + ps[2]];
          const bool clipped = vmax >= clip;
          np += p;
          nc += clipped;
          nb += clipped & (p < clip - 40);
          mad += clipped ? 0u : static_cast<uint32_t>(std::abs(l - p));
        }
        cn[cx] += 4;
        cp[cx] += np;
        cc[cx] += nc;
        cb[cx] += nb;
        cm[cx] += mad;
      }
    }
    for (; x < w; x += mstep) {
      const int cx = pow2 ? (x >> shift) : x / block;
      const uint8_t *pl = rl + x * nch, *ps = rs + x * nch;
      const int vmax = std::max(pl[0], std::max(pl[1], pl[2]));
      const int l = luma3(pl), p = imf16[luma3(ps)];
      cn[cx]++;
      cp[cx] += p;
      if (vmax >= clip) {
        cc[cx]++;
        cb[cx] += p < clip - 40;
      } else {
        cm[cx] += static_cast<uint32_t>(std::abs(l - p));
      }
    }
  }
  out.long_clip.create(out.low, CV_32F);
  cv::Mat raw(out.low, CV_8U);
  for (int cy = 0; cy < lh; ++cy) {
    float *clipf = out.long_clip.ptr<float>(cy);
    uint8_t *m = raw.ptr<uint8_t>(cy);
    for (int cx = 0; cx < lw; ++cx) {
      const size_t i = static_cast<size_t>(cy) * lw + cx;
      const float n = static_cast<float>(std::max(1u, cell_n_[i]));
      clipf[cx] = cell_clip_[i] / n;
      const float mean_pred = cell_pred_[i] / n;
      const float mad = cell_mad_[i] / n;
      const bool moving =
          mad > params.ghost_abs + params.ghost_rel * mean_pred || cell_bad_[i] / n > 0.25f;
      m[cx] = moving ? 255 : 0;
    }
  }
  if (!with_motion) {
    out.motion.create(out.low, CV_8U);
    out.motion.setTo(0);
    out.motion_fraction = 0.0;
    return;
  }
  cv::dilate(raw, out.motion, cv::Mat::ones(3, 3, CV_8U));
  out.motion_fraction = cv::countNonZero(out.motion) / static_cast<double>(lw * lh);
}

} // namespace hdr
} // namespace sf
