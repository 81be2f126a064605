#include "specular/miyazaki.h"

#include "specular/pixel_access.h"
#include "specular/row_kernels.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace sf {
namespace specular {

namespace {
constexpr float kSqrt3_2 = 0.86602540378f;
constexpr float kInvSqrt3 = 0.57735026919f;
} // namespace

cv::Vec3f rgbToM(const cv::Vec3f &c) {
  return {c[0] - 0.5f * c[1] - 0.5f * c[2], kSqrt3_2 * (c[1] - c[2]), (c[0] + c[1] + c[2]) / 3.0f};
}

cv::Vec3f mToRgb(const cv::Vec3f &m) {
  return {m[2] + (2.0f / 3.0f) * m[0], m[2] - m[0] / 3.0f + m[1] * kInvSqrt3,
          m[2] - m[0] / 3.0f - m[1] * kInvSqrt3};
}

template <typename Out> void Miyazaki::run(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  const RowKernels &K = rowKernels();
  const int step = in.channels();
  const int ostep = out.type() == CV_32FC3 ? 3 : out.channels();
  const bool four = step == 4 && ostep == 4;
  const float s_floor = (float)params_.min_saturation;
  /* q_d in 8.8 fixed point, widened by the noise tolerance. */
  const float qscale = (float)(1.0 + params_.tolerance) / 256.0f;
  q_.create(in.size(), CV_16UC1);
  /* Pass 1: the ratio q = m3 / s per pixel (8.8 fixed point; 65535 = does not vote). */
  for (int y = 0; y < in.rows; ++y) {
    if (four)
      K.ratio[1](in.ptr<uint8_t>(y), q_.ptr<uint16_t>(y), in.cols, s_floor);
    else if (step == 4)
      K.ratio[1](in.ptr<uint8_t>(y), q_.ptr<uint16_t>(y), in.cols, s_floor);
    else
      K.ratio[0](in.ptr<uint8_t>(y), q_.ptr<uint16_t>(y), in.cols, s_floor);
  }
  /* The filter in M space: local minimum of the ratio (a separable rectangle erosion). */
  const int k = 2 * params_.radius + 1;
  cv::erode(q_, qmin_, cv::getStructuringElement(cv::MORPH_RECT, {k, k}), {-1, -1}, 1,
            cv::BORDER_REPLICATE);
  /* Pass 2: m3_d = min(m3, q_d s); back to RGB. Only m3 changed, so the inverse rotation
   * subtracts m3 - m3_d from every channel (hue and saturation are kept). */
  for (int y = 0; y < in.rows; ++y) {
    const uint8_t *p = in.ptr<uint8_t>(y);
    const uint16_t *qd = qmin_.ptr<uint16_t>(y);
    uint8_t *rm = removed ? removed->ptr<uint8_t>(y) : nullptr;
    if constexpr (std::is_same<Out, float>::value) {
      float *o = out.ptr<float>(y);
      for (int x = 0; x < in.cols; ++x, p += step, o += ostep) {
        const cv::Vec3f mv = rgbToM(cv::Vec3f(p[0], p[1], p[2]));
        const float s = std::sqrt(mv[0] * mv[0] + mv[1] * mv[1]);
        /* No voter in the window (achromatic surroundings): nothing to compare with, keep. */
        const float m3d = qd[x] == 65535 ? mv[2] : std::min(mv[2], qd[x] * qscale * s);
        const cv::Vec3f rgb = mToRgb(cv::Vec3f(mv[0], mv[1], m3d));
        for (int c = 0; c < 3; ++c)
          o[c] = rgb[c] * (1.0f / 255.0f);
        if (rm)
          rm[x] = clampU8((int)(mv[2] - m3d + 0.5f));
      }
    } else {
      uint8_t *o = out.ptr<uint8_t>(y);
      if (four)
        K.clamp[1](p, qd, o, rm, in.cols, qscale);
      else
        K.clamp[0](p, qd, o, rm, in.cols, qscale);
    }
  }
}

void Miyazaki::apply(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  colourPixelStep(in);
  checkOutput(in, out);
  if (removed)
    removed->create(in.size(), CV_8UC1);
  if (out.type() == CV_32FC3)
    run<float>(in, out, removed);
  else
    run<uint8_t>(in, out, removed);
}

} // namespace specular
} // namespace sf
