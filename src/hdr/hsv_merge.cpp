#include "hdr/hsv_merge.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core/hal/intrin.hpp>

namespace sf {
namespace hdr {

namespace {

/* One pixel of the merge (the SIMD path computes the non-white case identically and hands
 * white pixels to this function). Returns whether the pixel was white. */
template <int NCH, int OFF>
inline bool mergePixel(const uint8_t *l, const uint8_t *s, uint8_t *o, const uint16_t *lut,
                       uint16_t keep, int white_level, int sat_fx, bool moving) {
  const int l0 = l[OFF], l1 = l[OFF + 1], l2 = l[OFF + 2];
  const int vl = std::max(l0, std::max(l1, l2));
  const int nl = std::min(l0, std::min(l1, l2));
  /* white: V high and S = (V - min) / V small (fixed point 8.8) */
  const bool white = !moving && vl >= white_level && ((vl - nl) << 8) <= sat_fx * vl;
  if (white) {
    const int s0 = s[OFF], s1 = s[OFF + 1], s2 = s[OFF + 2];
    const int vs = std::max(s0, std::max(s1, s2));
    const uint32_t k = lut[(vl << 8) | vs];
    o[OFF] = static_cast<uint8_t>(std::min<uint32_t>(255u, (s0 * k + 128) >> 8));
    o[OFF + 1] = static_cast<uint8_t>(std::min<uint32_t>(255u, (s1 * k + 128) >> 8));
    o[OFF + 2] = static_cast<uint8_t>(std::min<uint32_t>(255u, (s2 * k + 128) >> 8));
  } else {
    o[OFF] = static_cast<uint8_t>((l0 * keep + 128) >> 8);
    o[OFF + 1] = static_cast<uint8_t>((l1 * keep + 128) >> 8);
    o[OFF + 2] = static_cast<uint8_t>((l2 * keep + 128) >> 8);
  }
  if (NCH == 4)
    o[OFF == 0 ? 3 : 0] = l[OFF == 0 ? 3 : 0];
  return white;
}

template <int NCH, int OFF>
void mergeRows(const cv::Mat &L, const cv::Mat &S, cv::Mat &O, const uint16_t *lut, uint16_t keep,
               int white_level, int sat_fx, const cv::Mat *motion, int block,
               uint64_t *white_count) {
  const int w = L.cols;
  int shift = 0;
  while ((1 << shift) < block)
    ++shift;
  uint64_t nwhite = 0;
  for (int y = 0; y < L.rows; ++y) {
    const uint8_t *l = L.ptr<uint8_t>(y);
    const uint8_t *s = S.ptr<uint8_t>(y);
    uint8_t *o = O.ptr<uint8_t>(y);
    const uint8_t *mrow = motion ? motion->ptr<uint8_t>(y >> shift) : nullptr;
    int x = 0;
#if CV_SIMD128
    /* Non-white pixels are the long bytes times a constant, so 16 pixels are processed as raw
     * bytes without deinterleaving; a chunk with any byte at or above the white level may hold
     * white pixels and is redone per pixel (the same maths). */
    const cv::v_uint16x8 vkeep = cv::v_setall_u16(keep), c128 = cv::v_setall_u16(128);
    const cv::v_uint8x16 vwl = cv::v_setall_u8(static_cast<uchar>(std::min(255, white_level)));
    /* 4-byte pixels: keep the padding byte of the long image */
    uchar padmask[16];
    for (int i = 0; i < 16; ++i)
      padmask[i] = (NCH == 4 && (i & 3) == (OFF == 0 ? 3 : 0)) ? 0xFF : 0;
    const cv::v_uint8x16 vpad = cv::v_load(padmask);
    for (; x + 16 <= w; x += 16) {
      const uint8_t *lp = l + NCH * x;
      uint8_t *op = o + NCH * x;
      bool maybe_white = false;
      for (int k = 0; k < NCH; ++k) {
        const cv::v_uint8x16 v = cv::v_load(lp + 16 * k);
        /* padding bytes (often 0xFF) do not count */
        const cv::v_uint8x16 colour = NCH == 4 ? cv::v_select(vpad, cv::v_setzero_u8(), v) : v;
        maybe_white = maybe_white || cv::v_check_any(colour >= vwl);
        cv::v_uint16x8 lo, hi;
        cv::v_expand(v, lo, hi);
        cv::v_uint8x16 r = cv::v_pack(cv::v_shr<8>(cv::v_mul_wrap(lo, vkeep) + c128),
                                      cv::v_shr<8>(cv::v_mul_wrap(hi, vkeep) + c128));
        if (NCH == 4)
          r = cv::v_select(vpad, v, r);
        cv::v_store(op + 16 * k, r);
      }
      if (maybe_white) {
        for (int k = x; k < x + 16; ++k)
          nwhite += mergePixel<NCH, OFF>(l + NCH * k, s + NCH * k, o + NCH * k, lut, keep,
                                         white_level, sat_fx, mrow && mrow[k >> shift]);
      }
    }
#endif
    for (; x < w; ++x)
      nwhite += mergePixel<NCH, OFF>(l + NCH * x, s + NCH * x, o + NCH * x, lut, keep, white_level,
                                     sat_fx, mrow && mrow[x >> shift]);
  }
  *white_count = nwhite;
}

} // namespace

void HsvMerger::buildLut(int dark) {
  /* V_sum = V_long + (V_short - dark) lies in [0, 510 - dark]; scaling by 255 / (510 - dark)
   * brings it back into range for every frame with the same dark level (no per-frame max,
   * so the brightness does not pump with the content). */
  lut_.resize(256 * 256);
  const double k = 255.0 / (510.0 - dark);
  keep_scale_ = static_cast<uint16_t>(std::lround(256.0 * k));
  for (int vl = 0; vl < 256; ++vl) {
    for (int vs = 0; vs < 256; ++vs) {
      const double vout = (vl + std::max(0, vs - dark)) * k;
      /* the short pixel's RGB is rescaled from V_short to V_out (H, S kept) */
      const double scale = vout / std::max(1, vs);
      lut_[(vl << 8) | vs] = static_cast<uint16_t>(std::min(65535.0, std::round(256.0 * scale)));
    }
  }
  lut_dark_ = dark;
}

void HsvMerger::merge(const cv::Mat &L, const cv::Mat &S, int off, const HsvMergeParams &p,
                      const cv::Mat *motion, int block, cv::Mat &O) {
  CV_Assert(L.size() == S.size() && L.type() == S.type() && O.size() == L.size() &&
            O.type() == L.type());
  CV_Assert(L.type() == CV_8UC3 || (L.type() == CV_8UC4 && (off == 0 || off == 1)));
  CV_Assert(L.type() == CV_8UC4 || off == 0);
  CV_Assert(block > 0 && (block & (block - 1)) == 0);
  if (motion)
    CV_Assert(motion->type() == CV_8U && motion->rows * block >= L.rows &&
              motion->cols * block >= L.cols);

  /* darkest level of the short image: low quantile of V on a sparse grid */
  uint32_t hist[256] = {};
  const int nch = L.channels();
  const int step = (L.cols * L.rows > 64 * 64) ? 4 : 1;
  uint32_t n = 0;
  for (int y = 0; y < S.rows; y += step) {
    const uint8_t *s = S.ptr<uint8_t>(y) + off;
    for (int x = 0; x < S.cols; x += step, ++n) {
      const uint8_t *q = s + x * nch;
      hist[std::max(q[0], std::max(q[1], q[2]))]++;
    }
  }
  const double target = p.dark_quantile * n;
  int dark = 0;
  for (uint32_t acc = 0; dark < 255; ++dark) {
    acc += hist[dark];
    if (acc > target)
      break;
  }
  dark_level_ = dark;
  if (dark != lut_dark_)
    buildLut(dark);

  const int sat_fx = static_cast<int>(std::lround(256.0 * p.white_saturation));
  uint64_t nwhite = 0;
  if (nch == 3)
    mergeRows<3, 0>(L, S, O, lut_.data(), keep_scale_, p.white_level, sat_fx, motion, block,
                    &nwhite);
  else if (off == 0)
    mergeRows<4, 0>(L, S, O, lut_.data(), keep_scale_, p.white_level, sat_fx, motion, block,
                    &nwhite);
  else
    mergeRows<4, 1>(L, S, O, lut_.data(), keep_scale_, p.white_level, sat_fx, motion, block,
                    &nwhite);
  white_fraction_ = static_cast<double>(nwhite) / (static_cast<double>(L.rows) * L.cols);
}

} // namespace hdr
} // namespace sf
