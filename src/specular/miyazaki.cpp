#include "specular/miyazaki.h"

#include "specular/pixel_access.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

namespace {
constexpr float kSqrt3_2 = 0.86602540378f;
constexpr float kInvSqrt3 = 0.57735026919f;
}  // namespace

cv::Vec3f rgbToM (const cv::Vec3f &c)
{
  return {c[0] - 0.5f * c[1] - 0.5f * c[2], kSqrt3_2 * (c[1] - c[2]), (c[0] + c[1] + c[2]) / 3.0f};
}

cv::Vec3f mToRgb (const cv::Vec3f &m)
{
  return {m[2] + (2.0f / 3.0f) * m[0], m[2] - m[0] / 3.0f + m[1] * kInvSqrt3,
      m[2] - m[0] / 3.0f - m[1] * kInvSqrt3};
}

template <typename Out> void Miyazaki::run (const cv::Mat &in, cv::Mat &out, cv::Mat *removed)
{
  const int step = in.channels ();
  const int ostep = out.type () == CV_32FC3 ? 3 : out.channels ();
  const float s_floor = (float) params_.min_saturation;
  q_.create (in.size (), CV_16UC1);
  /* Pass 1: the ratio q = m3 / s per pixel (8.8 fixed point; 65535 = does not vote). */
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t> (y);
    uint16_t *q = q_.ptr<uint16_t> (y);
    for (int x = 0; x < in.cols; ++x, p += step) {
      const float r = p[0], g = p[1], b = p[2];
      const float m1 = r - 0.5f * (g + b), m2 = kSqrt3_2 * (g - b), m3 = (r + g + b) * (1.0f / 3);
      const float s = std::sqrt (m1 * m1 + m2 * m2);
      const float v = s >= s_floor ? m3 * 256.0f / s : 65535.0f;
      q[x] = (uint16_t) std::min (v, 65535.0f);
    }
  }
  /* The filter in M space: local minimum of the ratio (a separable rectangle erosion). */
  const int k = 2 * params_.radius + 1;
  cv::erode (q_, qmin_, cv::getStructuringElement (cv::MORPH_RECT, {k, k}), {-1, -1}, 1,
      cv::BORDER_REPLICATE);
  /* Pass 2: m3_d = min(m3, q_d s); back to RGB (only m3 changed, so this subtracts
   * m3 - m3_d from every channel). */
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t> (y);
    const uint16_t *qd = qmin_.ptr<uint16_t> (y);
    Out *o = out.ptr<Out> (y);
    uint8_t *rm = removed ? removed->ptr<uint8_t> (y) : nullptr;
    for (int x = 0; x < in.cols; ++x, p += step, o += ostep) {
      const float r = p[0], g = p[1], b = p[2];
      const float m1 = r - 0.5f * (g + b), m2 = kSqrt3_2 * (g - b), m3 = (r + g + b) * (1.0f / 3);
      const float s = std::sqrt (m1 * m1 + m2 * m2);
      /* No voter in the window (achromatic surroundings): nothing to compare with, keep. */
      const float m3d = qd[x] == 65535 ? m3 : std::min (m3, qd[x] * (1.0f / 256.0f) * s);
      const float d = m3 - m3d;
      if constexpr (std::is_same<Out, float>::value)
        writeMinus (p, d, o);
      else
        writeMinus (p, (int) (d * 256.0f + 0.5f), o);
      if (rm)
        rm[x] = clampU8 ((int) (d + 0.5f));
    }
  }
}

void Miyazaki::apply (const cv::Mat &in, cv::Mat &out, cv::Mat *removed)
{
  colourPixelStep (in);
  checkOutput (in, out);
  if (removed)
    removed->create (in.size (), CV_8UC1);
  if (out.type () == CV_32FC3)
    run<float> (in, out, removed);
  else
    run<uint8_t> (in, out, removed);
}

}  // namespace specular
}  // namespace sf
