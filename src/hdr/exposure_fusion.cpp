#include "hdr/exposure_fusion.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

namespace sf {
namespace hdr {

namespace {

/* Mertens weight of one thumbnail (values 0..255), written to `wgt` (CV_32F). */
void mertensWeight(const cv::Mat &thumb, const FusionParams &p, cv::Mat &gray, cv::Mat &lap,
                   cv::Mat &wgt) {
  const int lw = thumb.cols, lh = thumb.rows;
  gray.create(thumb.size(), CV_32F);
  wgt.create(thumb.size(), CV_32F);
  for (int y = 0; y < lh; ++y) {
    const float *t = thumb.ptr<float>(y);
    float *g = gray.ptr<float>(y);
    for (int x = 0; x < lw; ++x)
      g[x] = (t[3 * x] + t[3 * x + 1] + t[3 * x + 2]) * (1.f / (3.f * 255.f));
  }
  cv::Laplacian(gray, lap, CV_32F, 1, 1.0, 0.0, cv::BORDER_REFLECT101);
  const float inv2s2 = 1.f / (2.f * p.exposedness_sigma * p.exposedness_sigma);
  const bool unit =
      p.contrast_weight == 1.f && p.saturation_weight == 1.f && p.exposedness_weight == 1.f;
  for (int y = 0; y < lh; ++y) {
    const float *t = thumb.ptr<float>(y);
    const float *g = gray.ptr<float>(y);
    const float *lp = lap.ptr<float>(y);
    float *w = wgt.ptr<float>(y);
    for (int x = 0; x < lw; ++x) {
      const float r = t[3 * x] * (1.f / 255.f), gg = t[3 * x + 1] * (1.f / 255.f),
                  b = t[3 * x + 2] * (1.f / 255.f);
      const float m = g[x];
      const float sat =
          std::sqrt(((r - m) * (r - m) + (gg - m) * (gg - m) + (b - m) * (b - m)) / 3.f);
      const float e = std::exp(
          -((r - 0.5f) * (r - 0.5f) + (gg - 0.5f) * (gg - 0.5f) + (b - 0.5f) * (b - 0.5f)) *
          inv2s2);
      const float c = std::fabs(lp[x]);
      float v;
      if (unit)
        v = c * sat * e;
      else
        v = std::pow(c, p.contrast_weight) * std::pow(sat, p.saturation_weight) *
            std::pow(e, p.exposedness_weight);
      w[x] = v + 1e-12f;
    }
  }
}

/* Fixed-point per-pixel maths of the full-size pass (the SIMD path computes exactly this):
 * A, M in 1/128 (0..128), D in quarter levels; guard from the long pixel's max channel. */
struct GuardParams {
  int g1;    /* level where a long pixel's weight reaches 0 */
  int range; /* g1 - fade start */
  int gk;    /* floor(32767 / range): (g1 - v) * gk >> 8 is the guard in 1/128 */
};

inline int guardOf(int vmax, const GuardParams &g) {
  const int gd = std::clamp(g.g1 - vmax, 0, g.range);
  return gd >= g.range ? 128 : (gd * g.gk) >> 8;
}

template <int NCH, int OFF>
inline void fusePixel(const uint8_t *l, const uint8_t *s, uint8_t *o, int A, int M, int D0, int D1,
                      int D2, const GuardParams &gp) {
  const int l0 = l[OFF], l1 = l[OFF + 1], l2 = l[OFF + 2];
  const int g = guardOf(std::max(l0, std::max(l1, l2)), gp);
  const int gm = g + ((M * (128 - g)) >> 7);
  const int a = (A * gm) >> 7;
  const int d[3] = {D0, D1, D2};
  const int lv[3] = {l0, l1, l2};
  for (int c = 0; c < 3; ++c) {
    const int sv = s[OFF + c];
    const int v = sv + ((a * (lv[c] - sv) + 64) >> 7) + ((d[c] + 2) >> 2);
    o[OFF + c] = static_cast<uint8_t>(std::clamp(v, 0, 255));
  }
  if (NCH == 4)
    o[OFF == 0 ? 3 : 0] = l[OFF == 0 ? 3 : 0];
}

#if CV_SIMD128
/* 8 pixels' worth (one int16 half) of the pixel maths. */
inline cv::v_int16x8 fuseChannel(const cv::v_int16x8 &a, const cv::v_int16x8 &l,
                                 const cv::v_int16x8 &s, const cv::v_int16x8 &d) {
  const cv::v_int16x8 c64 = cv::v_setall_s16(64), c2 = cv::v_setall_s16(2);
  const cv::v_int16x8 t = cv::v_shr<7>(cv::v_mul_wrap(a, l - s) + c64);
  return s + t + cv::v_shr<2>(d + c2);
}

inline cv::v_int16x8 effectiveWeight(const cv::v_int16x8 &vmax, const cv::v_int16x8 &A,
                                     const cv::v_int16x8 &M, const GuardParams &gp) {
  const cv::v_int16x8 zero = cv::v_setzero_s16(), c128 = cv::v_setall_s16(128);
  const cv::v_int16x8 range = cv::v_setall_s16(static_cast<short>(gp.range));
  cv::v_int16x8 gd = cv::v_setall_s16(static_cast<short>(gp.g1)) - vmax;
  gd = cv::v_min(cv::v_max(gd, zero), range);
  cv::v_int16x8 g = cv::v_shr<8>(cv::v_reinterpret_as_s16(
      cv::v_mul_wrap(cv::v_reinterpret_as_u16(gd), cv::v_setall_u16(static_cast<ushort>(gp.gk)))));
  g = cv::v_select(gd >= range, c128, g);
  const cv::v_int16x8 gm = g + cv::v_shr<7>(cv::v_mul_wrap(M, c128 - g));
  return cv::v_shr<7>(cv::v_mul_wrap(A, gm));
}
#endif

template <int NCH, int OFF>
void fuseRowFixed(const uint8_t *l, const uint8_t *s, uint8_t *o, int w, const int16_t *A,
                  const int16_t *M, const int16_t *D0, const int16_t *D1, const int16_t *D2,
                  const GuardParams &gp) {
  int x = 0;
#if CV_SIMD128
  for (; x + 16 <= w; x += 16) {
    cv::v_uint8x16 lc[4], sc[4];
    if (NCH == 3) {
      cv::v_load_deinterleave(l + 3 * x, lc[0], lc[1], lc[2]);
      cv::v_load_deinterleave(s + 3 * x, sc[0], sc[1], sc[2]);
    } else {
      cv::v_load_deinterleave(l + 4 * x, lc[0], lc[1], lc[2], lc[3]);
      cv::v_load_deinterleave(s + 4 * x, sc[0], sc[1], sc[2], sc[3]);
    }
    const cv::v_uint8x16 vmax8 = cv::v_max(lc[OFF], cv::v_max(lc[OFF + 1], lc[OFF + 2]));
    cv::v_uint16x8 vm_lo, vm_hi;
    cv::v_expand(vmax8, vm_lo, vm_hi);
    const cv::v_int16x8 a_lo =
        effectiveWeight(cv::v_reinterpret_as_s16(vm_lo), cv::v_load(A + x), cv::v_load(M + x), gp);
    const cv::v_int16x8 a_hi = effectiveWeight(cv::v_reinterpret_as_s16(vm_hi),
                                               cv::v_load(A + x + 8), cv::v_load(M + x + 8), gp);
    const int16_t *Dp[3] = {D0, D1, D2};
    cv::v_uint8x16 oc[4];
    for (int c = 0; c < 3; ++c) {
      cv::v_uint16x8 l_lo, l_hi, s_lo, s_hi;
      cv::v_expand(lc[OFF + c], l_lo, l_hi);
      cv::v_expand(sc[OFF + c], s_lo, s_hi);
      const cv::v_int16x8 r_lo = fuseChannel(a_lo, cv::v_reinterpret_as_s16(l_lo),
                                             cv::v_reinterpret_as_s16(s_lo), cv::v_load(Dp[c] + x));
      const cv::v_int16x8 r_hi =
          fuseChannel(a_hi, cv::v_reinterpret_as_s16(l_hi), cv::v_reinterpret_as_s16(s_hi),
                      cv::v_load(Dp[c] + x + 8));
      oc[OFF + c] = cv::v_pack_u(r_lo, r_hi);
    }
    if (NCH == 3) {
      cv::v_store_interleave(o + 3 * x, oc[0], oc[1], oc[2]);
    } else {
      oc[OFF == 0 ? 3 : 0] = lc[OFF == 0 ? 3 : 0];
      cv::v_store_interleave(o + 4 * x, oc[0], oc[1], oc[2], oc[3]);
    }
  }
#endif
  for (; x < w; ++x)
    fusePixel<NCH, OFF>(l + NCH * x, s + NCH * x, o + NCH * x, A[x], M[x], D0[x], D1[x], D2[x], gp);
}

/* One plane of a thumbnail row upsampled to full width (linear, cell centres at
 * (i + 0.5) * block - 0.5, clamped at the borders); SIMD for the usual block of 8. */
void upsampleRow(const int16_t *src, int lw, int block, const int *xi, const int *xa, int16_t *dst,
                 int w) {
  int x = 0;
#if CV_SIMD128
  if (block == 8) {
    /* pixels 8i+4 .. 8i+11 lie between cells i and i+1 with weights (16 + 32k) / 256 */
    const cv::v_int16x8 t7(16 << 7, 48 << 7, 80 << 7, 112 << 7, 144 << 7, 176 << 7, 208 << 7,
                           240 << 7);
    for (; x < std::min(4, w); ++x)
      dst[x] = src[0];
    for (int i = 0; i + 1 < lw && x + 8 <= w; ++i, x += 8) {
      const cv::v_int16x8 va = cv::v_setall_s16(src[i]);
      const cv::v_int16x8 vd = cv::v_setall_s16(static_cast<short>(2 * (src[i + 1] - src[i])));
      cv::v_store(dst + x, va + cv::v_mul_hi(vd, t7));
    }
  }
#endif
  for (; x < w; ++x) {
    const int x0 = xi[x], x1 = std::min(lw - 1, x0 + 1), t = xa[x];
    const int va = src[x0], vb = src[x1];
    dst[x] = static_cast<int16_t>(va + (((2 * (vb - va)) * (t << 7)) >> 16));
  }
}

/* dst = a + ((b - a) * t) >> 8 for t in 0..255, as the SIMD mul_hi computes it. */
void lerpRow(const int16_t *a, const int16_t *b, int t, int16_t *dst, int n) {
  int i = 0;
#if CV_SIMD128
  const cv::v_int16x8 vt = cv::v_setall_s16(static_cast<short>(t << 7));
  for (; i + 8 <= n; i += 8) {
    const cv::v_int16x8 va = cv::v_load(a + i), vb = cv::v_load(b + i);
    cv::v_store(dst + i, va + cv::v_mul_hi(cv::v_shl<1>(vb - va), vt));
  }
#endif
  for (; i < n; ++i)
    dst[i] = static_cast<int16_t>(a[i] + (((2 * (b[i] - a[i])) * (t << 7)) >> 16));
}

} // namespace

void ExposureFusion::lowResolution(const PairAnalysis &a, const FusionParams &p, bool deghost) {
  const cv::Size low = a.low;
  mertensWeight(a.long_thumb, p, gray_, lap_, wl_);
  mertensWeight(a.short_thumb, p, gray_, lap_, ws_);
  weight_.create(low, CV_32F);
  cv::Mat msoft;
  if (deghost && !a.motion.empty()) {
    a.motion.convertTo(msoft, CV_32F, 1.0 / 255.0);
    cv::blur(msoft, msoft, cv::Size(3, 3), cv::Point(-1, -1), cv::BORDER_REPLICATE);
    cv::Mat hard;
    a.motion.convertTo(hard, CV_32F, 1.0 / 255.0);
    cv::max(msoft, hard, msoft);
  }
  for (int y = 0; y < low.height; ++y) {
    const float *wl = wl_.ptr<float>(y), *ws = ws_.ptr<float>(y);
    const float *clip = a.long_clip.ptr<float>(y);
    const float *m = msoft.empty() ? nullptr : msoft.ptr<float>(y);
    float *w = weight_.ptr<float>(y);
    for (int x = 0; x < low.width; ++x) {
      /* partly clipped cells: their mean hides the clipped pixels, so discount them */
      const float keep = (1.f - clip[x]) * (1.f - clip[x]);
      const float l = wl[x] * keep + 1e-12f;
      float v = l / (l + ws[x]);
      if (m && m[x] > 0.f) /* motion: the long exposure alone */
        v = (1.f - m[x]) * v + m[x];
      w[x] = v;
    }
  }

  /* Laplacian-pyramid blend of the thumbnails with the Gaussian pyramid of the weight. */
  int levels = 0;
  for (int s = std::min(low.width, low.height); s >= 8 && levels < 6; s /= 2)
    ++levels;
  wd_.create(low, CV_32FC(5));
  if (levels < 2) {
    for (int y = 0; y < low.height; ++y) {
      const float *w = weight_.ptr<float>(y);
      float *o = wd_.ptr<float>(y);
      const float *m = msoft.empty() ? nullptr : msoft.ptr<float>(y);
      for (int x = 0; x < low.width; ++x) {
        o[5 * x] = w[x];
        o[5 * x + 1] = m ? m[x] : 0.f;
        o[5 * x + 2] = o[5 * x + 3] = o[5 * x + 4] = 0.f;
      }
    }
    return;
  }
  gw_.resize(levels);
  pl_.resize(levels);
  ps_.resize(levels);
  gw_[0] = weight_;
  a.long_thumb.copyTo(pl_[0]);
  a.short_thumb.copyTo(ps_[0]);
  for (int i = 1; i < levels; ++i) {
    cv::pyrDown(gw_[i - 1], gw_[i]);
    cv::pyrDown(pl_[i - 1], pl_[i]);
    cv::pyrDown(ps_[i - 1], ps_[i]);
  }
  cv::Mat up;
  for (int i = 0; i < levels - 1; ++i) { /* Gaussian -> Laplacian levels */
    cv::pyrUp(pl_[i + 1], up, pl_[i].size());
    pl_[i] -= up;
    cv::pyrUp(ps_[i + 1], up, ps_[i].size());
    ps_[i] -= up;
  }
  cv::Mat fused;
  for (int i = levels - 1; i >= 0; --i) {
    cv::Mat band(pl_[i].size(), CV_32FC3);
    for (int y = 0; y < band.rows; ++y) {
      const float *w = gw_[i].ptr<float>(y);
      const float *l = pl_[i].ptr<float>(y), *s = ps_[i].ptr<float>(y);
      float *b = band.ptr<float>(y);
      for (int x = 0; x < band.cols; ++x)
        for (int c = 0; c < 3; ++c)
          b[3 * x + c] = s[3 * x + c] + w[x] * (l[3 * x + c] - s[3 * x + c]);
    }
    if (fused.empty()) {
      fused = band;
    } else {
      cv::pyrUp(fused, up, band.size());
      fused = up + band;
    }
  }
  for (int y = 0; y < low.height; ++y) {
    const float *w = weight_.ptr<float>(y);
    const float *f = fused.ptr<float>(y);
    const float *l = a.long_thumb.ptr<float>(y), *s = a.short_thumb.ptr<float>(y);
    const float *m = msoft.empty() ? nullptr : msoft.ptr<float>(y);
    float *o = wd_.ptr<float>(y);
    for (int x = 0; x < low.width; ++x) {
      const float fade = m ? 1.f - m[x] : 1.f;
      o[5 * x] = w[x];
      o[5 * x + 1] = m ? m[x] : 0.f;
      for (int c = 0; c < 3; ++c) {
        const float plain = s[3 * x + c] + w[x] * (l[3 * x + c] - s[3 * x + c]);
        o[5 * x + 2 + c] = fade * (f[3 * x + c] - plain);
      }
    }
  }
}

void ExposureFusion::merge(const cv::Mat &L, const cv::Mat &S, int off, const PairAnalysis &a,
                           const FusionParams &p, bool deghost, cv::Mat &O) {
  CV_Assert(L.size() == S.size() && L.type() == S.type() && O.size() == L.size() &&
            O.type() == L.type());
  CV_Assert(L.type() == CV_8UC3 || (L.type() == CV_8UC4 && (off == 0 || off == 1)));
  CV_Assert(L.type() == CV_8UC4 || off == 0);
  CV_Assert(a.full == L.size() && !a.long_thumb.empty());

  lowResolution(a, p, deghost);

  GuardParams gp;
  gp.g1 = std::max(p.clip_fade_start + 1, p.clip_fade_end);
  gp.range = std::max(1, gp.g1 - p.clip_fade_start);
  gp.gk = 32767 / gp.range;

  const int w = L.cols, h = L.rows, lw = a.low.width, lh = a.low.height, B = a.block;
  xi_.resize(w);
  xa_.resize(w);
  for (int x = 0; x < w; ++x) {
    const float fx = (x + 0.5f) / B - 0.5f;
    int x0 = static_cast<int>(std::floor(fx));
    float t = fx - x0;
    if (x0 < 0) {
      x0 = 0;
      t = 0.f;
    }
    if (x0 >= lw - 1) {
      x0 = lw - 1;
      t = 0.f;
    }
    xi_[x] = x0;
    xa_[x] = static_cast<int>(t * 256.f + 0.5f);
  }
  /* thumbnail rows in fixed point, five planes per row: A (1/128), D0, D1, D2 (quarter
   * levels), M (1/128); M last so that rows without motion can skip it */
  fixed_.create(lh, lw * 5, CV_16S);
  row_has_motion_.assign(lh, 0);
  for (int cy = 0; cy < lh; ++cy) {
    const float *src = wd_.ptr<float>(cy);
    int16_t *dst = fixed_.ptr<int16_t>(cy);
    for (int cx = 0; cx < lw; ++cx) {
      dst[cx] = static_cast<int16_t>(std::clamp(src[5 * cx], 0.f, 1.f) * 128.f + 0.5f);
      for (int c = 0; c < 3; ++c)
        dst[(1 + c) * lw + cx] = static_cast<int16_t>(
            std::floor(std::clamp(src[5 * cx + 2 + c], -2000.f, 2000.f) * 4.f + 0.5f));
      const int16_t m = static_cast<int16_t>(std::clamp(src[5 * cx + 1], 0.f, 1.f) * 128.f + 0.5f);
      dst[4 * lw + cx] = m;
      row_has_motion_[cy] |= m != 0;
    }
  }
  const size_t plane = static_cast<size_t>(w);
  for (auto &r : hrow_)
    r.resize(plane * 5);
  hrow_y_[0] = hrow_y_[1] = -1;
  row_.assign(plane * 5, 0);
  last_row_motion_ = false;

  /* horizontally upsampled thumbnail row, five planes of w values each */
  auto hrow = [&](int cy) -> const int16_t * {
    for (int k = 0; k < 2; ++k)
      if (hrow_y_[k] == cy)
        return hrow_[k].data();
    const int k = (hrow_y_[0] == cy - 1) ? 1 : 0;
    int16_t *d = hrow_[k].data();
    const int nplanes = row_has_motion_[cy] ? 5 : 4;
    for (int c = 0; c < nplanes; ++c)
      upsampleRow(fixed_.ptr<int16_t>(cy) + c * lw, lw, B, xi_.data(), xa_.data(), d + c * plane,
                  w);
    if (nplanes == 4)
      std::fill(d + 4 * plane, d + 5 * plane, 0);
    hrow_y_[k] = cy;
    return d;
  };

  const int nch = L.channels();
  for (int y = 0; y < h; ++y) {
    const float fy = (y + 0.5f) / B - 0.5f;
    int cy0 = static_cast<int>(std::floor(fy));
    float t = fy - cy0;
    if (cy0 < 0) {
      cy0 = 0;
      t = 0.f;
    }
    if (cy0 >= lh - 1) {
      cy0 = lh - 1;
      t = 0.f;
    }
    const int cy1 = std::min(lh - 1, cy0 + 1);
    const int16_t *h0 = hrow(cy0);
    const int16_t *h1 = hrow(cy1);
    const int ty = std::min(255, static_cast<int>(std::lround(t * 256.f)));
    const bool motion_rows = row_has_motion_[cy0] || row_has_motion_[cy1];
    lerpRow(h0, h1, ty, row_.data(), static_cast<int>(plane * (motion_rows ? 5 : 4)));
    if (!motion_rows && last_row_motion_)
      std::fill(row_.begin() + 4 * plane, row_.end(), 0);
    last_row_motion_ = motion_rows;
    const int16_t *A = row_.data(), *D0 = A + plane, *D1 = D0 + plane, *D2 = D1 + plane,
                  *M = D2 + plane;
    const uint8_t *l = L.ptr<uint8_t>(y);
    const uint8_t *s = S.ptr<uint8_t>(y);
    uint8_t *o = O.ptr<uint8_t>(y);
    if (nch == 3)
      fuseRowFixed<3, 0>(l, s, o, w, A, M, D0, D1, D2, gp);
    else if (off == 0)
      fuseRowFixed<4, 0>(l, s, o, w, A, M, D0, D1, D2, gp);
    else
      fuseRowFixed<4, 1>(l, s, o, w, A, M, D0, D1, D2, gp);
  }
}

} // namespace hdr
} // namespace sf
