#include "hdr/pair_analysis.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace sf {
namespace hdr {

namespace {

inline int luma3(const uint8_t *p) {
  return (p[0] + p[1] + p[2]) / 3;
}

} // namespace

void blockThumbnail(const cv::Mat &img, int color_offset, int block, cv::Mat &thumb,
                    cv::Mat *clip_fraction, int clip_level) {
  CV_Assert(img.type() == CV_8UC3 || img.type() == CV_8UC4);
  CV_Assert(block > 0);
  const int w = img.cols, h = img.rows, nch = img.channels();
  const int lw = (w + block - 1) / block, lh = (h + block - 1) / block;
  thumb.create(lh, lw, CV_32FC3);
  if (clip_fraction)
    clip_fraction->create(lh, lw, CV_32F);
  std::vector<uint32_t> sums(static_cast<size_t>(lw) * 3);
  std::vector<uint32_t> clips(lw);
  for (int cy = 0; cy < lh; ++cy) {
    std::fill(sums.begin(), sums.end(), 0u);
    std::fill(clips.begin(), clips.end(), 0u);
    const int y0 = cy * block, y1 = std::min(h, y0 + block);
    for (int y = y0; y < y1; ++y) {
      const uint8_t *row = img.ptr<uint8_t>(y) + color_offset;
      for (int cx = 0; cx < lw; ++cx) {
        const int x0 = cx * block, x1 = std::min(w, x0 + block);
        uint32_t a = 0, b = 0, c = 0, k = 0;
        for (int x = x0; x < x1; ++x) {
          const uint8_t *p = row + x * nch;
          a += p[0];
          b += p[1];
          c += p[2];
          k += std::max(p[0], std::max(p[1], p[2])) >= clip_level;
        }
        sums[3 * cx] += a;
        sums[3 * cx + 1] += b;
        sums[3 * cx + 2] += c;
        clips[cx] += k;
      }
    }
    float *out = thumb.ptr<float>(cy);
    float *cf = clip_fraction ? clip_fraction->ptr<float>(cy) : nullptr;
    for (int cx = 0; cx < lw; ++cx) {
      const int x0 = cx * block, x1 = std::min(w, x0 + block);
      const float inv = 1.f / static_cast<float>((x1 - x0) * (y1 - y0));
      out[3 * cx] = sums[3 * cx] * inv;
      out[3 * cx + 1] = sums[3 * cx + 1] * inv;
      out[3 * cx + 2] = sums[3 * cx + 2] * inv;
      if (cf)
        cf[cx] = clips[cx] * inv;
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
                           const PairAnalysisParams &params, bool with_motion, PairAnalysis &out) {
  CV_Assert(long_img.size() == short_img.size() && long_img.type() == short_img.type());
  const int block = params.block;
  out.block = block;
  out.full = long_img.size();
  blockThumbnail(long_img, color_offset, block, out.long_thumb, &out.long_clip, params.clip_level);
  blockThumbnail(short_img, color_offset, block, out.short_thumb);
  out.low = out.long_thumb.size();
  const cv::Scalar ml = cv::mean(out.long_thumb), ms = cv::mean(out.short_thumb);
  out.long_mean = (ml[0] + ml[1] + ml[2]) / 3.0;
  out.short_mean = (ms[0] + ms[1] + ms[2]) / 3.0;

  /* Joint histogram of (short, long) luma on a sparse full-resolution grid: the per-bin
   * median is the IMF. Pixels (not thumbnails) so that edges do not bias the curve. */
  const int nch = long_img.channels();
  const int w = long_img.cols, h = long_img.rows;
  const int step = (w * h > 64 * 64) ? 4 : 1;
  std::fill(joint_.begin(), joint_.end(), 0u);
  double sum_l = 0, sum_s = 0;
  for (int y = step / 2; y < h; y += step) {
    const uint8_t *rl = long_img.ptr<uint8_t>(y) + color_offset;
    const uint8_t *rs = short_img.ptr<uint8_t>(y) + color_offset;
    for (int x = step / 2; x < w; x += step) {
      const int l = luma3(rl + x * nch), s = luma3(rs + x * nch);
      joint_[(s >> 2) * 64 + (l >> 2)]++;
      if (l >= 16 && l <= 235 && s >= 4) {
        sum_l += l;
        sum_s += s;
      }
    }
  }
  out.exposure_ratio = sum_s > 0 ? sum_l / sum_s : 1.0;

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

  if (!with_motion) {
    out.motion.create(out.low, CV_8U);
    out.motion.setTo(0);
    out.motion_fraction = 0.0;
    return;
  }

  /* Motion: mean |long - IMF(short)| per cell on every second pixel of every second row, and
   * the fraction of pixels clipped in the long frame although the short one predicts a level
   * well below the clip (something bright moved in). */
  const int lw = out.low.width, lh = out.low.height;
  score_.create(out.low, CV_32F);
  count_.create(out.low, CV_32F);
  clipbad_.create(out.low, CV_32F);
  score_.setTo(0);
  count_.setTo(0);
  clipbad_.setTo(0);
  cv::Mat pred_sum = cv::Mat::zeros(out.low, CV_32F);
  const int mstep = (block >= 4) ? 2 : 1;
  const int clip = params.clip_level;
  for (int y = 0; y < h; y += mstep) {
    const uint8_t *rl = long_img.ptr<uint8_t>(y) + color_offset;
    const uint8_t *rs = short_img.ptr<uint8_t>(y) + color_offset;
    const int cy = y / block;
    float *sc = score_.ptr<float>(cy), *cn = count_.ptr<float>(cy);
    float *cb = clipbad_.ptr<float>(cy), *ps = pred_sum.ptr<float>(cy);
    for (int x = 0; x < w; x += mstep) {
      const int cx = x / block;
      const int l = luma3(rl + x * nch), s = luma3(rs + x * nch);
      const float p = out.imf[s];
      cn[cx] += 1.f;
      ps[cx] += p;
      if (l < clip)
        sc[cx] += std::fabs(l - p);
      else if (p < clip - 40)
        cb[cx] += 1.f;
    }
  }
  cv::Mat raw(out.low, CV_8U);
  for (int cy = 0; cy < lh; ++cy) {
    const float *sc = score_.ptr<float>(cy), *cn = count_.ptr<float>(cy);
    const float *cb = clipbad_.ptr<float>(cy), *ps = pred_sum.ptr<float>(cy);
    uint8_t *m = raw.ptr<uint8_t>(cy);
    for (int cx = 0; cx < lw; ++cx) {
      const float n = std::max(1.f, cn[cx]);
      const float mean_pred = ps[cx] / n;
      const float mad = sc[cx] / n;
      const bool moving =
          mad > params.ghost_abs + params.ghost_rel * mean_pred || cb[cx] / n > 0.25f;
      m[cx] = moving ? 255 : 0;
    }
  }
  cv::dilate(raw, out.motion, cv::Mat::ones(3, 3, CV_8U));
  out.motion_fraction = cv::countNonZero(out.motion) / static_cast<double>(lw * lh);
}

} // namespace hdr
} // namespace sf
