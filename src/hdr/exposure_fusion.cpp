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
                   cv::Mat &expo, cv::Mat &wgt) {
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
  /* well-exposedness: the exponent for every cell, then one vectorised cv::exp */
  expo.create(thumb.size(), CV_32F);
  for (int y = 0; y < lh; ++y) {
    const float *t = thumb.ptr<float>(y);
    float *e = expo.ptr<float>(y);
    for (int x = 0; x < lw; ++x) {
      const float r = t[3 * x] * (1.f / 255.f), gg = t[3 * x + 1] * (1.f / 255.f),
                  b = t[3 * x + 2] * (1.f / 255.f);
      e[x] =
          -((r - 0.5f) * (r - 0.5f) + (gg - 0.5f) * (gg - 0.5f) + (b - 0.5f) * (b - 0.5f)) * inv2s2;
    }
  }
  cv::exp(expo, expo);
  const bool unit =
      p.contrast_weight == 1.f && p.saturation_weight == 1.f && p.exposedness_weight == 1.f;
  for (int y = 0; y < lh; ++y) {
    const float *t = thumb.ptr<float>(y);
    const float *g = gray.ptr<float>(y);
    const float *lp = lap.ptr<float>(y);
    const float *ex = expo.ptr<float>(y);
    float *w = wgt.ptr<float>(y);
    for (int x = 0; x < lw; ++x) {
      const float r = t[3 * x] * (1.f / 255.f), gg = t[3 * x + 1] * (1.f / 255.f),
                  b = t[3 * x + 2] * (1.f / 255.f);
      const float m = g[x];
      const float sat =
          std::sqrt(((r - m) * (r - m) + (gg - m) * (gg - m) + (b - m) * (b - m)) / 3.f);
      const float e = ex[x];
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

/* planes per thumbnail row: A, D0..2, G0..2, M */
constexpr int kPlanes = 8;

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

/* dst = floor(clamp(src, lo, hi) * scale + 0.5) (n values; the same float operations in the
 * SIMD and scalar parts, so the result does not depend on n). */
void toFixed(const float *src, int n, float lo, float hi, float scale, int16_t *dst) {
  int i = 0;
#if CV_SIMD128
  const cv::v_float32x4 vlo = cv::v_setall_f32(lo), vhi = cv::v_setall_f32(hi),
                        vs = cv::v_setall_f32(scale), half = cv::v_setall_f32(0.5f);
  for (; i + 8 <= n; i += 8) {
    const cv::v_int32x4 a =
        cv::v_floor(cv::v_min(cv::v_max(cv::v_load(src + i), vlo), vhi) * vs + half);
    const cv::v_int32x4 b =
        cv::v_floor(cv::v_min(cv::v_max(cv::v_load(src + i + 4), vlo), vhi) * vs + half);
    cv::v_store(dst + i, cv::v_pack(a, b));
  }
#endif
  for (; i < n; ++i)
    dst[i] = static_cast<int16_t>(cvFloor(std::clamp(src[i], lo, hi) * scale + 0.5f));
}

} // namespace

void ExposureFusion::lowResolution(const PairAnalysis &a, const FusionParams &p, bool deghost) {
  const cv::Size low = a.low;
  mertensWeight(a.long_thumb, p, gray_, lap_, expo_, wl_);
  mertensWeight(a.short_thumb, p, gray_, lap_, expo_, ws_);
  weight_.create(low, CV_32F);
  /* all temporaries are members: a 240x135 float plane is above malloc's mmap threshold, so
   * fresh ones would be page-faulted in on every frame */
  const bool motion = deghost && !a.motion.empty();
  cv::Mat &msoft = msoft_;
  if (motion) {
    a.motion.convertTo(msoft, CV_32F, 1.0 / 255.0);
    cv::blur(msoft, msoft, cv::Size(3, 3), cv::Point(-1, -1), cv::BORDER_REPLICATE);
    a.motion.convertTo(hard_, CV_32F, 1.0 / 255.0);
    cv::max(msoft, hard_, msoft);
  }
  for (int y = 0; y < low.height; ++y) {
    const float *wl = wl_.ptr<float>(y), *ws = ws_.ptr<float>(y);
    const float *clip = a.long_clip.ptr<float>(y);
    const float *m = motion ? msoft.ptr<float>(y) : nullptr;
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
  const int lw = low.width;
  wd_.create(low.height, kPlanes * lw, CV_32F);
  if (levels < 2) {
    for (int y = 0; y < low.height; ++y) {
      const float *w = weight_.ptr<float>(y);
      float *o = wd_.ptr<float>(y);
      const float *m = motion ? msoft.ptr<float>(y) : nullptr;
      for (int x = 0; x < lw; ++x) {
        o[x] = w[x];
        o[7 * lw + x] = m ? m[x] : 0.f;
        for (int c = 0; c < 3; ++c) {
          o[(1 + c) * lw + x] = 0.f;
          o[(4 + c) * lw + x] =
              a.long_thumb.ptr<float>(y)[3 * x + c] - a.short_thumb.ptr<float>(y)[3 * x + c];
        }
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
  up_.resize(levels);
  band_.resize(levels);
  fused_.resize(levels);
  for (int i = 0; i < levels - 1; ++i) { /* Gaussian -> Laplacian levels */
    cv::pyrUp(pl_[i + 1], up_[i], pl_[i].size());
    pl_[i] -= up_[i];
    cv::pyrUp(ps_[i + 1], up_[i], ps_[i].size());
    ps_[i] -= up_[i];
  }
  for (int i = levels - 1; i >= 0; --i) {
    cv::Mat &band = band_[i];
    band.create(pl_[i].size(), CV_32FC3);
    for (int y = 0; y < band.rows; ++y) {
      const float *w = gw_[i].ptr<float>(y);
      const float *l = pl_[i].ptr<float>(y), *s = ps_[i].ptr<float>(y);
      float *b = band.ptr<float>(y);
      for (int x = 0; x < band.cols; ++x)
        for (int c = 0; c < 3; ++c)
          b[3 * x + c] = s[3 * x + c] + w[x] * (l[3 * x + c] - s[3 * x + c]);
    }
    if (i == levels - 1) {
      fused_[i] = band;
    } else {
      cv::pyrUp(fused_[i + 1], up_[i], band.size());
      cv::add(up_[i], band, fused_[i]);
    }
  }
  const cv::Mat &fused = fused_[0];
  for (int y = 0; y < low.height; ++y) {
    const float *w = weight_.ptr<float>(y);
    const float *f = fused.ptr<float>(y);
    const float *l = a.long_thumb.ptr<float>(y), *s = a.short_thumb.ptr<float>(y);
    const float *m = motion ? msoft.ptr<float>(y) : nullptr;
    float *o = wd_.ptr<float>(y);
    for (int x = 0; x < lw; ++x) {
      const float fade = m ? 1.f - m[x] : 1.f;
      /* fine detail from mostly one exposure (a sharper weight keeps its contrast); d keeps
       * the low frequencies those of the pyramid blend */
      const float wd = std::clamp(0.5f + p.detail_sharpness * (w[x] - 0.5f), 0.f, 1.f);
      o[x] = wd;
      o[7 * lw + x] = m ? m[x] : 0.f;
      for (int c = 0; c < 3; ++c) {
        const float plain = s[3 * x + c] + wd * (l[3 * x + c] - s[3 * x + c]);
        o[(1 + c) * lw + x] = fade * (f[3 * x + c] - plain);
        o[(4 + c) * lw + x] = l[3 * x + c] - s[3 * x + c];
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
  /* thumbnail rows in fixed point, kPlanes planes per row: A (1/128), D0..2 and G0..2 (quarter
   * levels), M (1/128); M last so that rows without motion can skip it */
  fixed_.create(lh, lw * kPlanes, CV_16S);
  row_has_motion_.assign(lh, 0);
  row_is_bright_.assign(lh, 0);
  for (int cy = 0; cy < lh; ++cy) {
    const float *src = wd_.ptr<float>(cy);
    int16_t *dst = fixed_.ptr<int16_t>(cy);
    /* A and M in 1/128 of [0, 1], D and G in quarter levels */
    static const float kLo[kPlanes] = {0.f, -2000.f, -2000.f, -2000.f, -255.f, -255.f, -255.f, 0.f};
    static const float kHi[kPlanes] = {1.f, 2000.f, 2000.f, 2000.f, 255.f, 255.f, 255.f, 1.f};
    static const float kScale[kPlanes] = {128.f, 4.f, 4.f, 4.f, 4.f, 4.f, 4.f, 128.f};
    for (int k = 0; k < kPlanes; ++k)
      toFixed(src + k * lw, lw, kLo[k], kHi[k], kScale[k], dst + k * lw);
    const int16_t *m = dst + 7 * lw;
    for (int cx = 0; cx < lw && !row_has_motion_[cy]; ++cx)
      row_has_motion_[cy] = m[cx] != 0;
    /* cells that may hold clipped long pixels (their mean hides a few) */
    const float *lt = a.long_thumb.ptr<float>(cy);
    const float *clip = a.long_clip.ptr<float>(cy);
    for (int cx = 0; cx < lw && !row_is_bright_[cy]; ++cx)
      row_is_bright_[cy] =
          std::max(lt[3 * cx], std::max(lt[3 * cx + 1], lt[3 * cx + 2])) >= 128.f || clip[cx] > 0.f;
  }
  const int nch = L.channels();
  const FusionKernels &K = kernels_ ? *kernels_ : fusionKernels();
  const int layout = nch == 3 ? 0 : (off == 0 ? 1 : 2);
  const size_t plane = static_cast<size_t>(w), il = plane * nch;
  /* per thumbnail row: AI, DI (interleaved, il each), G0..2, M (planar) */
  const size_t rowlen = 2 * il + 4 * plane;
  for (auto &r : hrow_)
    r.resize(rowlen);
  hrow_y_[0] = hrow_y_[1] = -1;
  row_.assign(rowlen, 0);
  zeros_.assign(plane, 0);
  planar_.resize(plane * kPlanes);

  /* horizontally upsampled thumbnail row, five planes of w values each */
  auto hrow = [&](int cy) -> const int16_t * {
    for (int k = 0; k < 2; ++k)
      if (hrow_y_[k] == cy)
        return hrow_[k].data();
    const int k = (hrow_y_[0] == cy - 1) ? 1 : 0;
    int16_t *d = hrow_[k].data();
    int16_t *pl = planar_.data();
    const int16_t *src = fixed_.ptr<int16_t>(cy);
    /* A, D0..2 to planar rows, interleaved below; G0..2 and M straight to the row cache.
     * G is only read between rows of which one is bright, so it is skipped elsewhere; M of
     * a row without motion is zero. */
    for (int c = 0; c < 4; ++c)
      upsampleRow(src + c * lw, lw, B, xi_.data(), xa_.data(), pl + c * plane, w);
    int16_t *gm = d + 2 * il;
    const bool g_used = row_is_bright_[cy] || (cy > 0 && row_is_bright_[cy - 1]) ||
                        (cy + 1 < lh && row_is_bright_[cy + 1]);
    if (g_used)
      for (int c = 4; c < 7; ++c)
        upsampleRow(src + c * lw, lw, B, xi_.data(), xa_.data(), gm + (c - 4) * plane, w);
    if (row_has_motion_[cy])
      upsampleRow(src + 7 * lw, lw, B, xi_.data(), xa_.data(), gm + 3 * plane, w);
    else
      std::fill(gm + 3 * plane, gm + 4 * plane, 0);
    const int16_t *Dp[3] = {pl + plane, pl + 2 * plane, pl + 3 * plane};
    K.interleave[layout](pl, Dp, d, d + il, w);
    hrow_y_[k] = cy;
    return d;
  };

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
    /* A and D always; G only near bright cells (it only acts on clipped long pixels), M
     * only near motion; the others read a row of zeros */
    const bool motion_rows = row_has_motion_[cy0] || row_has_motion_[cy1];
    const bool bright_rows = row_is_bright_[cy0] || row_is_bright_[cy1];
    const int n = static_cast<int>(plane);
    int16_t *r = row_.data();
    if (bright_rows)
      K.lerp(h0 + 2 * il, h1 + 2 * il, ty, r + 2 * il, 3 * n);
    if (motion_rows)
      K.lerp(h0 + 2 * il + 3 * plane, h1 + 2 * il + 3 * plane, ty, r + 2 * il + 3 * plane, n);
    const int16_t *zero = zeros_.data();
    const int16_t *g0 = r + 2 * il;
    const int16_t *G[3] = {bright_rows ? g0 : zero, bright_rows ? g0 + plane : zero,
                           bright_rows ? g0 + 2 * plane : zero};
    const int16_t *M = motion_rows ? g0 + 3 * plane : zero;
    const uint8_t *l = L.ptr<uint8_t>(y);
    const uint8_t *s = S.ptr<uint8_t>(y);
    uint8_t *o = O.ptr<uint8_t>(y);
    K.fuse[layout](l, s, o, w, h0, h1, h0 + il, h1 + il, ty, M, G, gp);
  }
}

} // namespace hdr
} // namespace sf
