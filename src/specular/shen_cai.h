/* Shen & Cai 2009 (Applied Optics 48(14):2711): the modified specular-free (MSF) image with the
 * published offset rule T_v = mean(Imin) + nu * std(Imin) and the smooth-transition correction
 * factor k, I_d = I - k * max(Imin - T_v, 0). */
#pragma once

#include "specular/sparse_components.h"

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

namespace sf {
namespace specular {

class ShenCai {
public:
  struct Params {
    double nu = 0.5; /* offset rule: T_v = mean + nu * std of min(R,G,B) */
    /* Clamp of k for video: k is a ratio of two small differences and jumps when the largest
     * highlight changes; outside [k_min, k_max] it is clamped (the published images have
     * 0.60..1.00). With no highlight region k = 1. */
    double k_min = 0.5;
    double k_max = 1.2;
  };

  void setParams(const Params &p) { params_ = p; }
  const Params &params() const { return params_; }

  /* Forget the statistics (the next apply() needs analyse() first, see hasStatistics()). */
  void reset();
  bool hasStatistics() const { return have_stats_; }

  /* Exact statistics of @img as published: T_v over the whole image, k from the largest
   * 8-connected highlight region at full resolution and its 5x5-dilation ring. */
  void analyse(const cv::Mat &img);

  /* Removes the specular component of @in with the current statistics, writing @out (8-bit,
   * may be @in itself, or CV_32FC3 unclipped in [0,1]) and, if given, the removed amount per
   * pixel in 8-bit levels to @removed (CV_8UC1). In the same pass it gathers the statistics
   * for the next frame (T_v at full resolution, k on every 8th row and column). */
  void apply(const cv::Mat &in, cv::Mat &out, cv::Mat *removed);

  double threshold() const { return tv_ / 255.0; } /* T_v in [0,1] */
  double k() const { return k_; }                  /* the factor in use (clamped) */
  double rawK() const { return raw_k_; }           /* before clamping */

private:
  struct RegionSums {
    double n[2] = {0, 0};
    double c[2][3] = {{0, 0, 0}, {0, 0, 0}};
    double beta[2] = {0, 0};
  };
  void setThreshold(double sum, double sumsq, double n, int max_min);
  void regionsFromMask(const cv::Mat &h, int dilate_size);
  void setK(const RegionSums &s);
  template <typename Out> void run(const cv::Mat &in, cv::Mat &out, cv::Mat *removed);

  Params params_;
  bool have_stats_ = false;
  double tv_ = 0;   /* levels */
  double hthr_ = 0; /* highlight-mask threshold on Imin: beta / max(beta) > 0.1 */
  double k_ = 1, raw_k_ = 1;
  cv::Mat h_;       /* highlight mask (half resolution in apply()) */
  cv::Mat regions_; /* 1 = largest highlight region D, 2 = ring S around it; 0 elsewhere */
  SparseComponents components_;
  cv::Mat dilated_, removed_tmp_;
  bool regions_half_ = true;
};

} // namespace specular
} // namespace sf
