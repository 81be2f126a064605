/* Miyazaki's colour-space method: rotate RGB into "M space" (m1, m2 span the chromatic plane,
 * m3 = (R+G+B)/3 lies along the white illuminant), filter m3 there, rotate back. A white
 * specular term only raises m3, so hue atan2(m2, m1) and saturation sqrt(m1^2 + m2^2) are kept.
 *
 * The filter (the project's construction, docs/despecular.md): for one diffuse material the
 * ratio q = m3 / s is constant and specular light only raises it, so the diffuse ratio is the
 * local minimum of q over a (2r+1)^2 window (pixels with s below a floor do not vote) and
 * m3_d = min(m3, q_d * s). */
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

namespace sf {
namespace specular {

/* The rotation, for tests and documentation: m = M * rgb and its inverse. */
cv::Vec3f rgbToM(const cv::Vec3f &rgb);
cv::Vec3f mToRgb(const cv::Vec3f &m);

class Miyazaki {
public:
  struct Params {
    int radius = 3;            /* half-size of the minimum window (px) */
    double min_saturation = 5; /* s below this (8-bit levels) carries no usable ratio */
    /* Pixels whose ratio is within this fraction above the local minimum are left alone:
     * sensor noise spreads q, and the minimum of a window picks its low tail. */
    double tolerance = 0.1;
  };
  void setParams(const Params &p) { params_ = p; }
  const Params &params() const { return params_; }

  /* Same contract as ShenCai::apply (no image-wide statistics: every frame stands alone). */
  void apply(const cv::Mat &in, cv::Mat &out, cv::Mat *removed);

private:
  /* Reference path (float output): whole-image passes and cv::erode. */
  void runFloat(const cv::Mat &in, cv::Mat &out, cv::Mat *removed);
  /* Video path (8-bit output): one streaming pass over the rows; the window minimum is
   * separable, so only the last 2 radius + 1 rows of ratios, m3 and s are kept (ring
   * buffers that stay in cache) and each output row is finished as soon as its window is
   * complete. Same integer results as the reference passes with BORDER_REPLICATE. */
  void runU8(const cv::Mat &in, cv::Mat &out, cv::Mat *removed);
  Params params_;
  cv::Mat q_, qmin_; /* float path: ratio m3/s in 8.8 fixed point (CV_16U), local minimum */
  std::vector<float> m3row_, ncsrow_; /* float path: the ratio kernel's unused float outputs */
  /* 8-bit path ring buffers, 2 radius + 2 rows each (output rows are finished in pairs):
   * horizontal minimum of q (fixed point), m3 and -(1 + tolerance) s / (q's fixed-point unit),
   * floats so that the clamp m3 + q_d (that) is one multiply-add; one padded row of q, the
   * vertical minima of a pair of rows, and the removed amount. */
  std::vector<uint16_t> ring_hmin_, qpad_, vmin_;
  std::vector<float> ring_m3_, ring_ncs_;
  std::vector<const uint16_t *> rows_;
  std::vector<uint8_t> dd_;
};

} // namespace specular
} // namespace sf
