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
  template <typename Out> void run(const cv::Mat &in, cv::Mat &out, cv::Mat *removed);
  Params params_;
  cv::Mat q_, qmin_; /* ratio m3/s in 8.8 fixed point (CV_16U), and its local minimum */
};

} // namespace specular
} // namespace sf
