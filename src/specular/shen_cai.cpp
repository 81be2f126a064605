#include "specular/shen_cai.h"

#include "specular/pixel_access.h"
#include "specular/row_kernels.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

namespace {
constexpr int kSample = 8; /* video statistics for k: every 8th row and column */
}

void ShenCai::reset() {
  have_stats_ = false;
  k_ = raw_k_ = 1;
  regions_.release();
}

void ShenCai::setThreshold(double sum, double sumsq, double n, int max_min) {
  const double mean = n > 0 ? sum / n : 0;
  /* MATLAB's std: N-1 normalisation. */
  const double var = n > 1 ? std::max(0.0, (sumsq - n * mean * mean) / (n - 1)) : 0;
  tv_ = mean + params_.nu * std::sqrt(var);
  /* H = mat2gray(beta) > 0.1 with beta = max(Imin - T_v, 0), i.e. Imin - T_v > 0.1 max(beta). */
  const double max_beta = std::max(0.0, max_min - tv_);
  hthr_ = max_beta > 0 ? tv_ + 0.1 * max_beta : 1e9;
}

void ShenCai::regionsFromMask(const cv::Mat &h, int dilate_size) {
  regions_.create(h.size(), CV_8UC1);
  regions_.setTo(0);
  const int n = components_.label(h);
  int best = 0, best_area = 0;
  for (int i = 1; i <= n; ++i) {
    const int a = components_.region(i).area;
    if (a > best_area) {
      best_area = a;
      best = i;
    }
  }
  if (best == 0)
    return;
  /* Work inside the region's bounding box grown by the dilation radius. */
  const int r = dilate_size / 2;
  const cv::Rect b = components_.region(best).box();
  cv::Rect box(b.x - r, b.y - r, b.width + 2 * r, b.height + 2 * r);
  box &= cv::Rect(0, 0, h.cols, h.rows);
  cv::Mat d = (components_.labels()(box) == best);
  cv::dilate(d, dilated_, cv::getStructuringElement(cv::MORPH_RECT, {dilate_size, dilate_size}),
             {-1, -1}, 1, cv::BORDER_CONSTANT, 0);
  cv::Mat reg = regions_(box);
  reg.setTo(2, dilated_);
  reg.setTo(1, d);
}

void ShenCai::setK(const RegionSums &s) {
  double k = 1.0;
  if (s.n[0] > 0 && s.n[1] > 0) {
    const double db = s.beta[0] / s.n[0] - s.beta[1] / s.n[1];
    if (db > 1e-6) {
      k = 1e30;
      for (int c = 0; c < 3; ++c)
        k = std::min(k, (s.c[0][c] / s.n[0] - s.c[1][c] / s.n[1]) / db);
    }
  }
  raw_k_ = k;
  k_ = std::clamp(k, params_.k_min, params_.k_max);
}

void ShenCai::analyse(const cv::Mat &img) {
  const int step = colourPixelStep(img);
  double sum = 0, sumsq = 0;
  int max_min = 0;
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t>(y);
    for (int x = 0; x < img.cols; ++x, p += step) {
      const int m = std::min({p[0], p[1], p[2]});
      sum += m;
      sumsq += m * m;
      max_min = std::max(max_min, m);
    }
  }
  setThreshold(sum, sumsq, (double)img.total(), max_min);

  h_.create(img.size(), CV_8UC1);
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t>(y);
    uint8_t *h = h_.ptr<uint8_t>(y);
    for (int x = 0; x < img.cols; ++x, p += step)
      h[x] = std::min({p[0], p[1], p[2]}) > hthr_ ? 1 : 0;
  }
  regionsFromMask(h_, 5);
  RegionSums s;
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t>(y);
    const uint8_t *r = regions_.ptr<uint8_t>(y);
    for (int x = 0; x < img.cols; ++x, p += step) {
      if (!r[x])
        continue;
      const int i = r[x] - 1;
      const double beta = std::max(0.0, std::min({p[0], p[1], p[2]}) - tv_);
      s.n[i] += 1;
      s.beta[i] += beta;
      for (int c = 0; c < 3; ++c)
        s.c[i][c] += p[c];
    }
  }
  setK(s);
  regions_half_ = false;
  have_stats_ = true;
}

template <typename Out> void ShenCai::run(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  const RowKernels &K = rowKernels();
  const int step = in.channels();
  const int ostep = out.type() == CV_32FC3 ? 3 : out.channels();
  const int sw = (in.cols + kSample - 1) / kSample, sh = (in.rows + kSample - 1) / kSample;
  h_.create(sh, sw, CV_8UC1);
  const bool have_regions =
      !regions_.empty() && regions_half_ && regions_.cols == sw && regions_.rows == sh;
  int64_t sum = 0, sumsq = 0;
  int max_min = 0;
  const int tv16 = (int)std::lround(tv_ * 16);
  const int k4096 = (int)std::lround(k_ * 4096);
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t>(y);
    uint8_t *rm = removed ? removed->ptr<uint8_t>(y) : nullptr;
    if constexpr (std::is_same<Out, float>::value) {
      /* Reference path (benchmarks): exact floating point, unclipped. */
      float *o = out.ptr<float>(y);
      for (int x = 0; x < in.cols; ++x, p += step, o += ostep) {
        const int m = std::min({p[0], p[1], p[2]});
        sum += m;
        sumsq += m * m;
        max_min = std::max(max_min, m);
        const double d = k_ * std::max(0.0, m - tv_);
        writeMinus(p, (float)d, o);
        if (rm)
          rm[x] = clampU8((int)std::lround(d));
      }
    } else {
      uint8_t *o = out.ptr<uint8_t>(y);
      if (step == 4 && ostep == 4)
        K.msf[1](p, o, rm, in.cols, tv16, k4096, sum, sumsq, max_min);
      else
        K.msf[0](p, o, rm, in.cols, tv16, k4096, sum, sumsq, max_min);
    }
  }
  /* Video statistics for k on a sparse grid (the input rows are re-read: in place, the output
   * differs from the input only where beta > 0, which the sums below account for). */
  RegionSums rs;
  for (int sy = 0; sy < sh; ++sy) {
    const uint8_t *src = (std::is_same<Out, float>::value || in.data != out.data)
                             ? in.ptr<uint8_t>(sy * kSample)
                             : nullptr;
    const uint8_t *dst = out.type() == CV_32FC3 ? nullptr : out.ptr<uint8_t>(sy * kSample);
    uint8_t *h = h_.ptr<uint8_t>(sy);
    const uint8_t *reg = have_regions ? regions_.ptr<uint8_t>(sy) : nullptr;
    for (int sx = 0; sx < sw; ++sx) {
      const int x = sx * kSample;
      int px[3];
      if (src) {
        for (int c = 0; c < 3; ++c)
          px[c] = src[x * step + c];
      } else {
        /* In place: undo the subtraction with the same integer delta. */
        const uint8_t *q = dst + x * ostep;
        const int dd = removed ? removed->ptr<uint8_t>(sy * kSample)[x] : -1;
        if (dd < 0) {
          h[sx] = 0;
          continue;
        }
        for (int c = 0; c < 3; ++c)
          px[c] = q[c] + dd; /* exact unless the channel was clipped at 0 */
      }
      const int m = std::min({px[0], px[1], px[2]});
      h[sx] = m > hthr_ ? 1 : 0;
      if (reg && reg[sx]) {
        const int i = reg[sx] - 1;
        rs.n[i] += 1;
        rs.beta[i] += std::max(0.0, m - tv_);
        for (int c = 0; c < 3; ++c)
          rs.c[i][c] += px[c];
      }
    }
  }
  /* Statistics for the next frame. k comes from this frame's pixels in the regions found on
   * the previous frame; the regions for the next frame from this frame's mask. */
  if (have_regions)
    setK(rs);
  setThreshold((double)sum, (double)sumsq, (double)in.total(), max_min);
  regionsFromMask(h_, 3);
  regions_half_ = true;
}

void ShenCai::apply(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  colourPixelStep(in);
  checkOutput(in, out);
  if (!have_stats_)
    analyse(in);
  /* The removed amount is needed in place to recover the input for the k statistics. */
  cv::Mat *rm = removed;
  if (!rm && in.data == out.data) {
    removed_tmp_.create(in.size(), CV_8UC1);
    rm = &removed_tmp_;
  } else if (rm) {
    rm->create(in.size(), CV_8UC1);
  }
  removed = rm;
  if (out.type() == CV_32FC3)
    run<float>(in, out, removed);
  else
    run<uint8_t>(in, out, removed);
}

} // namespace specular
} // namespace sf
