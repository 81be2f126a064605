#include "hdr/exposure_fusion.h"

#include <algorithm>
#include <cmath>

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

template <int NCH, int OFF>
void fuseRow(const uint8_t *l, const uint8_t *s, uint8_t *o, int w, const float *wrow,
             const float *mrow, const float *drow, const float *guard) {
  for (int x = 0; x < w; ++x, l += NCH, s += NCH, o += NCH) {
    const int l0 = l[OFF], l1 = l[OFF + 1], l2 = l[OFF + 2];
    const int vl = std::max(l0, std::max(l1, l2));
    /* clipped long pixels fade out, except in moving areas (the long frame alone there) */
    const float g = guard[vl];
    const float a = wrow[x] * (g + mrow[x] * (1.f - g));
    const float s0 = s[OFF], s1 = s[OFF + 1], s2 = s[OFF + 2];
    const float v0 = s0 + a * (l0 - s0) + drow[3 * x] + 0.5f;
    const float v1 = s1 + a * (l1 - s1) + drow[3 * x + 1] + 0.5f;
    const float v2 = s2 + a * (l2 - s2) + drow[3 * x + 2] + 0.5f;
    o[OFF] = static_cast<uint8_t>(std::clamp(v0, 0.f, 255.f));
    o[OFF + 1] = static_cast<uint8_t>(std::clamp(v1, 0.f, 255.f));
    o[OFF + 2] = static_cast<uint8_t>(std::clamp(v2, 0.f, 255.f));
    if (NCH == 4)
      o[OFF == 0 ? 3 : 0] = l[OFF == 0 ? 3 : 0];
  }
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

  float guard[256];
  const float g0 = static_cast<float>(p.clip_fade_start);
  const float g1 = static_cast<float>(std::max(p.clip_fade_start + 1, p.clip_fade_end));
  for (int v = 0; v < 256; ++v)
    guard[v] = std::clamp((g1 - v) / (g1 - g0), 0.f, 1.f);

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
    xa_[x] = t;
  }
  for (auto &r : hrow_)
    r.resize(static_cast<size_t>(w) * 5);
  hrow_y_[0] = hrow_y_[1] = -1;
  wrow_.resize(w);
  mrow_.resize(w);
  drow_.resize(static_cast<size_t>(w) * 3);

  auto hrow = [&](int cy) -> const float * {
    for (int k = 0; k < 2; ++k)
      if (hrow_y_[k] == cy)
        return hrow_[k].data();
    /* replace the slot not holding the row just below (rows are visited in order) */
    const int k = (hrow_y_[0] == cy - 1) ? 1 : 0;
    const float *src = wd_.ptr<float>(cy);
    float *d = hrow_[k].data();
    for (int x = 0; x < w; ++x) {
      const int x0 = xi_[x], x1 = std::min(lw - 1, x0 + 1);
      const float t = xa_[x];
      for (int c = 0; c < 5; ++c)
        d[5 * x + c] = src[5 * x0 + c] + t * (src[5 * x1 + c] - src[5 * x0 + c]);
    }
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
    const float *h0 = hrow(cy0);
    const float *h1 = hrow(cy1);
    float *wr = wrow_.data(), *mr = mrow_.data(), *dr = drow_.data();
    for (int x = 0; x < w; ++x) {
      wr[x] = h0[5 * x] + t * (h1[5 * x] - h0[5 * x]);
      mr[x] = h0[5 * x + 1] + t * (h1[5 * x + 1] - h0[5 * x + 1]);
      dr[3 * x] = h0[5 * x + 2] + t * (h1[5 * x + 2] - h0[5 * x + 2]);
      dr[3 * x + 1] = h0[5 * x + 3] + t * (h1[5 * x + 3] - h0[5 * x + 3]);
      dr[3 * x + 2] = h0[5 * x + 4] + t * (h1[5 * x + 4] - h0[5 * x + 4]);
    }
    const uint8_t *l = L.ptr<uint8_t>(y);
    const uint8_t *s = S.ptr<uint8_t>(y);
    uint8_t *o = O.ptr<uint8_t>(y);
    if (nch == 3)
      fuseRow<3, 0>(l, s, o, w, wr, mr, dr, guard);
    else if (off == 0)
      fuseRow<4, 0>(l, s, o, w, wr, mr, dr, guard);
    else
      fuseRow<4, 1>(l, s, o, w, wr, mr, dr, guard);
  }
}

} // namespace hdr
} // namespace sf
