/* Shared helpers for the per-pixel highlight-removal kernels: images are 8-bit, 3 or 4 bytes per
 * pixel (RGB/BGR/RGBx/BGRx/...), colour in the first three bytes of each pixel, any channel order
 * (every method here is symmetric in the channels under a white illuminant). */
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <stdexcept>

namespace sf {
namespace specular {

/* Checks that @img is an 8-bit 3- or 4-channel image and returns its byte stride per pixel. */
inline int colourPixelStep(const cv::Mat &img) {
  if (img.depth() != CV_8U || (img.channels() != 3 && img.channels() != 4))
    throw std::invalid_argument("specular removal needs an 8-bit image with 3 or 4 channels");
  return img.channels();
}

/* Output of a kernel: either 8-bit in the input's layout (may be the input itself: in place),
 * or CV_32FC3 in [0,1] units, unclipped (for comparison with published, unclipped results). */
inline void checkOutput(const cv::Mat &in, cv::Mat &out) {
  if (out.size() != in.size() || (out.type() != in.type() && out.type() != CV_32FC3))
    throw std::invalid_argument("specular removal output must match the input or be CV_32FC3");
}

inline uint8_t clampU8(int v) {
  return (uint8_t)(v < 0 ? 0 : (v > 255 ? 255 : v));
}

/* Writes in - delta (delta in 1/256 levels, same on all channels) to an 8-bit output pixel, or
 * the unclipped value to a float pixel. */
inline void writeMinus(const uint8_t *p, int delta256, uint8_t *o) {
  o[0] = clampU8((p[0] * 256 - delta256 + 128) >> 8);
  o[1] = clampU8((p[1] * 256 - delta256 + 128) >> 8);
  o[2] = clampU8((p[2] * 256 - delta256 + 128) >> 8);
}
inline void writeMinus(const uint8_t *p, float delta, float *o) {
  o[0] = (p[0] - delta) * (1.0f / 255.0f);
  o[1] = (p[1] - delta) * (1.0f / 255.0f);
  o[2] = (p[2] - delta) * (1.0f / 255.0f);
}

} // namespace specular
} // namespace sf
