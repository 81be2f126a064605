#include "specular/shen_cai.h"

#include "specular/pixel_access.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

void ShenCai::reset ()
{
  have_stats_ = false;
  k_ = raw_k_ = 1;
  regions_.release ();
}

void ShenCai::setThreshold (double sum, double sumsq, double n, int max_min)
{
  const double mean = n > 0 ? sum / n : 0;
  /* MATLAB's std: N-1 normalisation. */
  const double var = n > 1 ? std::max (0.0, (sumsq - n * mean * mean) / (n - 1)) : 0;
  tv_ = mean + params_.nu * std::sqrt (var);
  /* H = mat2gray(beta) > 0.1 with beta = max(Imin - T_v, 0), i.e. Imin - T_v > 0.1 max(beta). */
  const double max_beta = std::max (0.0, max_min - tv_);
  hthr_ = max_beta > 0 ? tv_ + 0.1 * max_beta : 1e9;
}

void ShenCai::regionsFromMask (const cv::Mat &h, int dilate_size)
{
  regions_.create (h.size (), CV_8UC1);
  regions_.setTo (0);
  const int n = cv::connectedComponentsWithStats (h, labels_, cc_stats_, cc_centroids_, 8, CV_32S);
  int best = 0, best_area = 0;
  for (int i = 1; i < n; ++i) {
    const int a = cc_stats_.at<int> (i, cv::CC_STAT_AREA);
    if (a > best_area) {
      best_area = a;
      best = i;
    }
  }
  if (best == 0)
    return;
  /* Work inside the region's bounding box grown by the dilation radius. */
  const int r = dilate_size / 2;
  cv::Rect box (cc_stats_.at<int> (best, cv::CC_STAT_LEFT) - r,
      cc_stats_.at<int> (best, cv::CC_STAT_TOP) - r,
      cc_stats_.at<int> (best, cv::CC_STAT_WIDTH) + 2 * r,
      cc_stats_.at<int> (best, cv::CC_STAT_HEIGHT) + 2 * r);
  box &= cv::Rect (0, 0, h.cols, h.rows);
  cv::Mat d = (labels_ (box) == best);
  cv::dilate (d, dilated_, cv::getStructuringElement (cv::MORPH_RECT, {dilate_size, dilate_size}),
      {-1, -1}, 1, cv::BORDER_CONSTANT, 0);
  cv::Mat reg = regions_ (box);
  reg.setTo (2, dilated_);
  reg.setTo (1, d);
}

void ShenCai::setK (const RegionSums &s)
{
  double k = 1.0;
  if (s.n[0] > 0 && s.n[1] > 0) {
    const double db = s.beta[0] / s.n[0] - s.beta[1] / s.n[1];
    if (db > 1e-6) {
      k = 1e30;
      for (int c = 0; c < 3; ++c)
        k = std::min (k, (s.c[0][c] / s.n[0] - s.c[1][c] / s.n[1]) / db);
    }
  }
  raw_k_ = k;
  k_ = std::clamp (k, params_.k_min, params_.k_max);
}

void ShenCai::analyse (const cv::Mat &img)
{
  const int step = colourPixelStep (img);
  double sum = 0, sumsq = 0;
  int max_min = 0;
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t> (y);
    for (int x = 0; x < img.cols; ++x, p += step) {
      const int m = std::min ({p[0], p[1], p[2]});
      sum += m;
      sumsq += m * m;
      max_min = std::max (max_min, m);
    }
  }
  setThreshold (sum, sumsq, (double) img.total (), max_min);

  h_.create (img.size (), CV_8UC1);
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t> (y);
    uint8_t *h = h_.ptr<uint8_t> (y);
    for (int x = 0; x < img.cols; ++x, p += step)
      h[x] = std::min ({p[0], p[1], p[2]}) > hthr_ ? 1 : 0;
  }
  regionsFromMask (h_, 5);
  RegionSums s;
  for (int y = 0; y < img.rows; ++y) {
    const uint8_t *p = img.ptr<uint8_t> (y);
    const uint8_t *r = regions_.ptr<uint8_t> (y);
    for (int x = 0; x < img.cols; ++x, p += step) {
      if (!r[x])
        continue;
      const int i = r[x] - 1;
      const double beta = std::max (0.0, std::min ({p[0], p[1], p[2]}) - tv_);
      s.n[i] += 1;
      s.beta[i] += beta;
      for (int c = 0; c < 3; ++c)
        s.c[i][c] += p[c];
    }
  }
  setK (s);
  regions_half_ = false;
  have_stats_ = true;
}

template <typename Out> void ShenCai::run (const cv::Mat &in, cv::Mat &out, cv::Mat *removed)
{
  const int step = in.channels ();
  const int ostep = out.type () == CV_32FC3 ? 3 : out.channels ();
  /* Per frame, the subtracted amount depends only on min(R,G,B): a 256-entry table. */
  int lut256[256];
  float lutf[256];
  uint8_t lut_removed[256];
  for (int m = 0; m < 256; ++m) {
    const double d = k_ * std::max (0.0, m - tv_);
    lut256[m] = (int) std::lround (d * 256);
    lutf[m] = (float) d;
    lut_removed[m] = clampU8 ((int) std::lround (d));
  }
  const int half_w = (in.cols + 1) / 2, half_h = (in.rows + 1) / 2;
  h_.create (half_h, half_w, CV_8UC1);
  const bool have_regions = !regions_.empty () && regions_half_ &&
      regions_.cols == half_w && regions_.rows == half_h;
  RegionSums s;
  int64_t sum = 0, sumsq = 0;
  int max_min = 0;
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t> (y);
    Out *o = out.ptr<Out> (y);
    uint8_t *rm = removed ? removed->ptr<uint8_t> (y) : nullptr;
    int64_t rsum = 0, rsumsq = 0;
    const bool sample_row = (y & 1) == 0;
    uint8_t *h = sample_row ? h_.ptr<uint8_t> (y / 2) : nullptr;
    const uint8_t *reg = sample_row && have_regions ? regions_.ptr<uint8_t> (y / 2) : nullptr;
    for (int x = 0; x < in.cols; ++x, p += step, o += ostep) {
      const int m = std::min ({p[0], p[1], p[2]});
      rsum += m;
      rsumsq += m * m;
      max_min = std::max (max_min, m);
      if (sample_row && (x & 1) == 0) {
        h[x / 2] = m > hthr_ ? 1 : 0;
        if (reg && reg[x / 2]) {
          const int i = reg[x / 2] - 1;
          s.n[i] += 1;
          s.beta[i] += std::max (0.0, m - tv_);
          for (int c = 0; c < 3; ++c)
            s.c[i][c] += p[c];
        }
      }
      if constexpr (std::is_same<Out, float>::value)
        writeMinus (p, lutf[m], o);
      else
        writeMinus (p, lut256[m], o);
      if (rm)
        rm[x] = lut_removed[m];
    }
    sum += rsum;
    sumsq += rsumsq;
  }
  /* Statistics for the next frame. k comes from this frame's pixels in the regions found on
   * the previous frame; the regions for the next frame from this frame's mask. */
  if (have_regions)
    setK (s);
  setThreshold ((double) sum, (double) sumsq, (double) in.total (), max_min);
  regionsFromMask (h_, 3); /* 3x3 at half resolution ~ the published 5x5 ring at full */
  regions_half_ = true;
}

void ShenCai::apply (const cv::Mat &in, cv::Mat &out, cv::Mat *removed)
{
  colourPixelStep (in);
  checkOutput (in, out);
  if (removed)
    removed->create (in.size (), CV_8UC1);
  if (!have_stats_)
    analyse (in);
  if (out.type () == CV_32FC3)
    run<float> (in, out, removed);
  else
    run<uint8_t> (in, out, removed);
}

}  // namespace specular
}  // namespace sf
